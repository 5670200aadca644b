// How a subcommand finds its cluster: net::resolveCluster (vmdsm launch, a host file,
// --coordinator or --rendezvous), or, in a program built with MPI and started by mpirun,
// mpiexec or srun, MPI itself (mpi_bootstrap.cpp): no rendezvous file and no secret file.
//
// MPI is only the bootstrap. Every rank binds its listening socket, the ranks allgather their
// addresses, rank 0 draws a fresh secret and broadcasts it in memory, and MPI is finalised
// before the first frame; the message layer stays our io_uring/TCP (docs/net.md "Launch").
//
// The MPI code is linked into the program, not into vmdsm_app, so that one build can hold
// programs for two MPI implementations (the tests run under Open MPI and MPICH). main() of such
// a program calls installMpiBootstrap() once, before any command runs; a program without MPI
// links mpi_bootstrap_none.cpp, whose installMpiBootstrap() does nothing.
//
// Threads: installMpiBootstrap from main() before any other thread; resolveCluster from the
// command's thread.
#pragma once

#include <string>

#include "base/result.h"
#include "net/bootstrap.h"

namespace vmdsm::app {

struct MpiBootstrap {
    std::string flavour;  // "Open MPI" or "MPICH", for messages and --version
    // Builds the whole configuration through MPI. `options` as from the command line;
    // `envSize` the world size the launcher's variables claim (0 if none), to name a program
    // built for another MPI than the launcher's.
    Result<net::ClusterConfig> (*resolve)(const net::BootstrapOptions& options, int envSize) = nullptr;
};

void installMpiBootstrap();                      // defined per program (see above)
void setMpiBootstrap(const MpiBootstrap& mpi);   // called by installMpiBootstrap
const MpiBootstrap* mpiBootstrap();              // nullptr in a program without MPI

// The launcher's claim, if an MPI launcher started this process and no option says where the
// cluster is: the world size its variables give (OMPI_COMM_WORLD_SIZE, PMI_SIZE, PMIX_SIZE,
// SLURM_NTASKS), else 0. Under `vmdsm launch`, or with --rank, --coordinator, --rendezvous or
// --hostfile, or with VMDSM_MPI=0 in the environment, it is 0: the MPI bootstrap is not used.
int mpiLauncherSize(const net::BootstrapOptions& options,
                    const net::Environment& env = net::processEnvironment());

// net::resolveCluster, or the MPI bootstrap where mpiLauncherSize() > 1 and the program has one
// (run once: later calls in the process return the first answer, with the same listening
// socket, which the join that uses it takes over).
Result<net::ClusterConfig> resolveCluster(const net::BootstrapOptions& options);

}  // namespace vmdsm::app
