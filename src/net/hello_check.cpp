#include "net/hello_check.h"

#include <algorithm>

#include "net/message_limits.h"

namespace vmdsm::net {

Status checkHello(const Hello& h, int rank, int size, const std::vector<PeerJoinState>& peers) {
    if (h.clusterSize != uint32_t(size))
        return fail(ErrorCode::kRefused, "hello for a cluster of ", h.clusterSize,
                    " ranks, this one has ", size);
    if (h.toRank != rank)
        return fail(ErrorCode::kRefused, "hello addressed to rank ", h.toRank, ", this is rank ",
                    rank);
    if (h.fromRank < 0 || h.fromRank >= size || h.fromRank == rank)
        return fail(ErrorCode::kRefused, "hello from rank ", h.fromRank,
                    ", not another rank of 0..", size - 1);
    if (peers.size() != size_t(size))
        return fail(ErrorCode::kInvalidArgument, "checkHello: ", peers.size(),
                    " peer states for ", size, " ranks");
    const int from = h.fromRank;
    const PeerJoinState& p = peers[size_t(from)];
    if (h.purpose == ConnectionPurpose::kMesh) {
        if (h.channelIndex != 0)
            return fail(ErrorCode::kRefused, "mesh connection from rank ", from,
                        " with channel index ", int(h.channelIndex), " (must be 0)");
        if (from < rank)
            return fail(ErrorCode::kRefused, "mesh connection from lower rank ", from,
                        " (rank ", rank, " connects to lower ranks itself)");
        if (p.mesh) return fail(ErrorCode::kRefused, "a second mesh connection from rank ", from);
        return {};
    }
    if (h.purpose != ConnectionPurpose::kChannel)
        return fail(ErrorCode::kRefused, "hello with unknown purpose ", int(h.purpose));
    if (h.channelIndex >= limits::kMaxChannelsPerPeer)
        return fail(ErrorCode::kRefused, "channel index ", int(h.channelIndex), " from rank ",
                    from, " is beyond the limit of ", limits::kMaxChannelsPerPeer,
                    " channels per peer");
    if (p.channels < 0 && rank == 0)
        return fail(ErrorCode::kRefused, "channel ", int(h.channelIndex), " from rank ", from,
                    ", which has not registered");
    if (p.channels >= 0)
        if (Status s = checkHeldChannel(from, h.channelIndex, p); !s) return s;
    if (std::find(p.channelIndices.begin(), p.channelIndices.end(), h.channelIndex) !=
        p.channelIndices.end())
        return fail(ErrorCode::kRefused, "a second channel ", int(h.channelIndex), " from rank ",
                    from);
    return {};
}

Status checkHeldChannel(int from, uint8_t index, const PeerJoinState& peer) {
    if (peer.channels >= 0 && int(index) >= peer.channels)
        return fail(ErrorCode::kRefused, "channel index ", int(index), " from rank ", from,
                    ", which opens ", peer.channels, " channel(s) per peer");
    return {};
}

Status checkRegistration(const PeerEntry& e, int from) {
    if (e.channels > limits::kMaxChannelsPerPeer)
        return fail(ErrorCode::kRefused, "rank ", from, " registered ", int(e.channels),
                    " channels per peer, beyond the limit of ", limits::kMaxChannelsPerPeer);
    if (e.host.empty() || e.port == 0)
        return fail(ErrorCode::kRefused, "rank ", from, " registered an empty address");
    return {};
}

}  // namespace vmdsm::net
