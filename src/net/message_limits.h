// The stated limits of what a message may claim or make a process allocate (docs/net.md).
// Every decoder that reads a count, a size or an index from a peer checks it against these
// before it allocates or indexes anything, and refuses the message with an error that
// names the limit. They live in one header so that they can be read (and reviewed) together;
// each says who checks it.
//
// A peer that passed the handshake holds the cluster's secret, so these are not a defence
// against a determined insider; they keep a buggy, mismatched or forged peer from making a
// worker allocate gigabytes or index past a table (issue 18, items 3 and 4).
//
// Constants only; thread-safe.
#pragma once

#include <cstdint>

namespace vmdsm::net::limits {

// ---- the join (mesh_join.cpp, hello_check.h) ----
// Direct channels one rank opens to each peer (CommunicatorOptions::channelsPerPeer, a
// registration's channel count, a Hello's channel index < it).
inline constexpr int kMaxChannelsPerPeer = 16;

}  // namespace vmdsm::net::limits
