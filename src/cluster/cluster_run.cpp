// runCluster(): opens the volume, then runs this rank's part: one process (local_run.h), or the
// Communicator's join followed by the supervisor's run (supervisor_run.h) or a worker's
// (worker_run.h). The frame loop both the supervisor and the one-process run drive is in
// frame_loop.h.
#include "cluster/cluster_run.h"

#include <unistd.h>

#include <string>

#include "cluster/local_run.h"
#include "cluster/macrocell_exchange.h"
#include "cluster/opened_volume.h"
#include "cluster/protocol.h"
#include "cluster/supervisor_run.h"
#include "cluster/worker_run.h"
#include "net/communicator.h"
#include "vmdsm/net_transport.h"

namespace vmdsm::cluster {

std::string VolumeSource::describe() const {
    if (gen) return "procedural " + gen->kind + " t=" + std::to_string(gen->timestep);
    return "file " + file;
}

namespace {

// Registers the role's handlers and peer-lost callback on `comm`, joins the cluster, and on a
// failed join names whom this rank was waiting for.
template <class Role>
Status joinAs(Role& role, net::Communicator& comm, const net::ClusterConfig& cluster,
              const RunMessageSizes& sizes) {
    const int rank = cluster.rank;
    const bool isSupervisor = rank == 0;
    if (Status s = registerTypes(comm, role.handlers(), sizes); !s) return s.error();
    comm.onPeerLost([&role](int peer, std::string_view why) { role.onPeerLost(peer, why); });
    if (Status s = comm.join(cluster); !s) {
        // A join that timed out waiting for peers names them itself (with their host-file
        // addresses); say how they were launched. A worker's other failures are about reaching
        // rank 0: say where it looked.
        Error e = prefixed(s.error(), "joining the cluster: ");
        if (s.code() == ErrorCode::kTimeout)
            e.message += " (launched by " + cluster.source + ")";
        else if (!isSupervisor)
            e.message += "; could not join rank 0" +
                         (cluster.coordinator ? " at " + cluster.coordinator->toString() : "");
        return e;
    }
    // Everyone has read rank 0's address: the rendezvous file has served (none is left behind).
    if (isSupervisor && !cluster.rendezvousFile.empty()) (void)::unlink(cluster.rendezvousFile.c_str());
    return {};
}

}  // namespace

base::ResidentMemory processMemory() {
    auto m = base::residentMemory();
    return m ? *m : base::ResidentMemory{};
}

Result<RunSummary> runCluster(const net::ClusterConfig& cluster, const RunOptions& o,
                              const FrameCallback& onFrame) {
    if (Status s = o.dsm.validate(); !s) return s.error();
    auto opened = openVolume(o.volume);
    if (!opened) return opened.error();
    OpenedVolume& v = *opened;
    if (Status s = o.dsm.validateFor(v.layout()); !s) return s.error();
    if (cluster.size <= 1) return runLocal(o, v, onFrame);
    if (o.dsm.mode != dsm::DsmMode::kReplicated && cluster.size < 2)
        return fail("a DSM run needs at least one worker");

    net::CommunicatorOptions copt;
    copt.keepAliveSeconds = 3;
    copt.joinTimeout = o.startTimeout;
    net::Communicator comm(copt);
    auto transport = dsm::NetTransport::create(comm, uint32_t(v.layout().bytesPerBrick()));
    if (!transport) return transport.error();
    // The macrocell messages carry this volume's finest level, no more (net/message_limits.h).
    RunMessageSizes sizes;
    sizes.levelBytes = emptyFinestLevel(v.layout().dims(), v.mc).size() * sizeof(volume::MinMax);
    // The role's handlers run on the Communicator's loop thread: stop it before the role goes
    // (run() stops it on its own ways out; a failed join or start-up may not have).
    Result<RunSummary> out = fail("no run");
    if (cluster.rank == 0) {
        SupervisorRun sup(cluster, o, v, comm);
        Status joined = joinAs(sup, comm, cluster, sizes);
        out = joined ? sup.run(onFrame) : Result<RunSummary>(joined.error());
        comm.stop();
    } else {
        WorkerRun worker(cluster, o, v, comm, **transport);
        Status joined = joinAs(worker, comm, cluster, sizes);
        out = joined ? worker.run() : Result<RunSummary>(joined.error());
        comm.stop();
    }
    return out;
}

}  // namespace vmdsm::cluster
