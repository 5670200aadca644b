#include "app/version.h"

#include "app/cluster_bootstrap.h"
#include "app/version_info.h"  // generated at build time (cmake/VersionHeader.cmake)

namespace vmdsm::app {

std::string versionString() {
    std::string v = std::string("vmdsm ") + VMDSM_VERSION + " (git " + VMDSM_GIT_REVISION + ")";
    if (const MpiBootstrap* mpi = mpiBootstrap()) v += ", MPI bootstrap: " + mpi->flavour;
    return v;
}

}  // namespace vmdsm::app
