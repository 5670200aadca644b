// The mesh join (bootstrap) of a Communicator (communicator.h, join()): connects every rank to
// every other rank, each connection authenticated with the shared secret (auth.h), plus the
// direct channels each rank opens to every peer.
//
//   rank 0   listens (or takes cfg.listenFd), publishes its address in the rendezvous file if
//            there is one, waits for every other rank's Register (its listening address and its
//            channel count), then sends everybody the peer table (wire.h).
//   rank r   finds rank 0 (coordinator address or rendezvous file; retrying while it is not up,
//            but not when the secrets differ), registers, reads the peer table, connects a mesh
//            connection to every rank below it and its channels to every rank.
// Meanwhile an acceptor thread ("vmdsm-join") accepts every incoming connection and hands each
// to a handshake thread of its own ("vmdsm-handshake", with its own deadline), so silent or slow
// strangers cannot hold the real ranks back; HandshakeSlots bounds how many are in progress per
// source and in all (handshake_slots.h says why it evicts the oldest rather than refuse the
// newest). The handshakes authenticate mesh connections from higher ranks and every peer's
// channels. Whatever arrives after the handshake stays in the socket for the event loop.
//
// THREADS. joinMesh() blocks the calling thread until the mesh is complete or the join timeout
// passes; the acceptor and handshake threads live only inside the call. The descriptors
// returned belong to the caller.
#pragma once

#include <atomic>
#include <cstdint>
#include <vector>

#include "net/bootstrap.h"
#include "net/communicator.h"
#include "net/net_log.h"
#include "net/socket.h"
#include "base/result.h"

namespace vmdsm::net {

struct JoinedMesh {
    std::vector<Fd> mesh;                      // by peer (none for this rank)
    std::vector<std::vector<Fd>> channelsIn;   // by peer: the server ends of its channels to us
    std::vector<std::vector<Fd>> channelsOut;  // by peer: our channels to it
};

// cfg and opt were validated by the caller (rank in range, size > 1, secret long enough).
// authFailures counts refused handshakes. Errors by code (communicator.h, join()): kTimeout
// when the join timed out waiting for peers, kAuth when rank 0 holds a different secret,
// kNotFound when rank 0 could not be reached; anything else has the code of its cause or none.
Result<JoinedMesh> joinMesh(const ClusterConfig& cfg, const CommunicatorOptions& opt,
                            const NetLog& log, std::atomic<uint64_t>& authFailures);

}  // namespace vmdsm::net
