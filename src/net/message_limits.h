// The stated limits of what a message may claim or make a process allocate (docs/net.md,
// "Limits"). Every decoder that reads a count, a size or an index from a peer checks it against
// these before it allocates or indexes anything, and refuses the message with an error that
// names the limit. They live in one header so that they can be read (and reviewed) together;
// each says who checks it.
//
// A peer that passed the handshake holds the cluster's secret, so these are not a defence
// against a determined insider; they keep a buggy, mismatched or forged peer from making a
// worker allocate gigabytes or index past a table.
//
// Constants only; thread-safe.
#pragma once

#include <cstdint>

namespace vmdsm::net::limits {

// ---- the join (mesh_join.cpp, hello_check.h) ----
// Direct channels one rank opens to each peer (CommunicatorOptions::channelsPerPeer, a
// registration's channel count, a Hello's channel index < it).
inline constexpr int kMaxChannelsPerPeer = 16;

// ---- a frame to render (cluster/protocol.cpp checkFrameLimits: decodeFrame on the workers, and
// the supervisor's frame loop before it sends a frame, so a viewer asking for too much gets a
// clear error for that frame) ----
inline constexpr uint32_t kMaxImageSide = 16384;              // width or height, pixels
inline constexpr uint64_t kMaxImagePixels = uint64_t(1) << 24;  // width × height (4096², 5K)
inline constexpr uint32_t kMaxTileSide = 1024;                // tile edge, pixels
inline constexpr uint64_t kMaxTilesPerFrame = uint64_t(1) << 20;
inline constexpr uint32_t kMaxTilesPerTask = 4096;
// Pixels of one task (tiles per task × tile area): the largest result buffer a worker makes
// for one task, 160 MiB of full pixels (40 bytes each).
inline constexpr uint64_t kMaxTaskPixels = uint64_t(1) << 22;
inline constexpr uint32_t kMaxFrameWorkers = 65536;  // the frame's list of live workers
inline constexpr uint32_t kMaxFrameLights = 8;

// ---- tasks (cluster/worker.cpp, protocol.cpp) ----
// Task numbers in one assignment; each must be a task of the frame, once.
inline constexpr uint32_t kMaxAssignTasks = 1u << 18;
// Result buffers one worker holds for tasks it has been given and not yet sent back: an
// assignment (or a static frame) that would go beyond it is refused.
inline constexpr uint64_t kMaxQueuedTaskBytes = uint64_t(1) << 30;
// The text of a task sent back without pixels (cluster/protocol.h kResultUnreadable).
inline constexpr uint32_t kMaxResultReasonBytes = 2048;

// ---- the DSM's brick requests (vmdsm/net_transport.cpp) ----
// A request asks for at most one brick's bytes (the transport's maxReplyBytes, this run's
// brick size), and never more than this whatever the brick.
inline constexpr uint64_t kMaxBrickRequestBytes = uint64_t(16) << 20;

// Macrocell levels (kPartialMc, kFullMc, kTimestepMc, kTimestepGrid) are bounded by this run's
// finest level, known from the volume before the join (cluster/protocol.h registerTypes).

}  // namespace vmdsm::net::limits
