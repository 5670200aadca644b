// A program built without MPI: under mpirun it needs --coordinator, --rendezvous or --hostfile,
// and a secret file (net/bootstrap.h).
#include "app/cluster_bootstrap.h"

namespace vmdsm::app {

void installMpiBootstrap() {}

}  // namespace vmdsm::app
