#include "app/cluster_bootstrap.h"

#include <cstdlib>
#include <optional>
#include <string_view>

namespace vmdsm::app {
namespace {

std::optional<MpiBootstrap>& installed() {
    static std::optional<MpiBootstrap> mpi;
    return mpi;
}

}  // namespace

void setMpiBootstrap(const MpiBootstrap& mpi) { installed() = mpi; }

const MpiBootstrap* mpiBootstrap() { return installed() ? &*installed() : nullptr; }

int mpiLauncherSize(const net::BootstrapOptions& o, const net::Environment& env) {
    if (o.rank || !o.coordinator.empty() || !o.rendezvousFile.empty() || !o.hostFile.empty())
        return 0;
    if (env(net::env_name::kRank)) return 0;  // vmdsm launch has said everything
    if (const char* off = env("VMDSM_MPI"); off && std::string_view(off) == "0") return 0;
    const bool mpiRank = env("OMPI_COMM_WORLD_RANK") || env("PMI_RANK") || env("PMIX_RANK") ||
                         env("SLURM_PROCID");
    if (!mpiRank) return 0;
    for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE", "SLURM_NTASKS"}) {
        if (const char* v = env(name)) {
            int n = std::atoi(v);
            if (n > 0) return n;
        }
    }
    return o.size ? *o.size : 0;
}

Result<net::ClusterConfig> resolveCluster(const net::BootstrapOptions& options) {
    const MpiBootstrap* mpi = mpiBootstrap();
    if (mpi && mpi->resolve) {
        if (int claimed = mpiLauncherSize(options); claimed > 1) {
            // MPI_Init may run once per process, and a command may ask twice (render asks
            // whether it runs on a cluster, then joins it): the second answer is the first.
            static std::optional<Result<net::ClusterConfig>> once;
            if (!once) once.emplace(mpi->resolve(options, claimed));
            return *once;
        }
    }
    return net::resolveCluster(options);
}

}  // namespace vmdsm::app
