// checkHello(), checkRegistration(): what an authenticated peer may claim while the cluster
// joins (mesh_join.cpp). A Hello whose MAC verifies proves the peer holds the secret, not that
// its fields fit this cluster; a connection that claims an out-of-range channel, a second mesh
// connection or a channel of a rank that has not registered would otherwise be counted towards
// the join and keep a real connection out. Every field is held against the
// cluster's configuration and what has arrived so far; a refused connection is closed and
// logged by the caller, and the join carries on for the real ranks.
//
// Pure functions of their arguments; thread-safe.
#pragma once

#include <cstdint>
#include <vector>

#include "base/result.h"
#include "net/auth.h"
#include "net/wire.h"

namespace vmdsm::net {

// What this rank knows, while it joins, of one peer's connections to it.
struct PeerJoinState {
    bool mesh = false;  // its mesh connection has been accepted
    // How many direct channels it opens to each peer: from its registration (rank 0) or the
    // peer table (the others); -1 while not known.
    int channels = -1;
    std::vector<uint8_t> channelIndices;  // channel indices accepted from it so far
};

// Ok, or an ErrorCode::kRefused error naming the field that does not fit: the cluster size,
// the ranks (range, self), the purpose's rules (a mesh connection only from a higher rank, once,
// with channel index 0; a channel index below the peer's channel count and
// limits::kMaxChannelsPerPeer, once each; at rank 0, only from a registered rank). Where the
// peer's channel count is not known yet (ranks other than 0 before the peer table arrives) a
// channel is held to kMaxChannelsPerPeer now and to its count once known (checkHeldChannel).
// `peers` has one entry per rank.
Status checkHello(const Hello& h, int rank, int size, const std::vector<PeerJoinState>& peers);

// A channel accepted before its peer's channel count was known, held against it now.
Status checkHeldChannel(int from, uint8_t index, const PeerJoinState& peer);

// Rank 0: a registration from rank `from` (its listening address and channel count).
Status checkRegistration(const PeerEntry& e, int from);

}  // namespace vmdsm::net
