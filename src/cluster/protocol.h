// The supervisor/worker protocol over net::Communicator (paper §3, Figure 2). Message types
// (bodies little-endian, packed by Writer/Reader below; every decode checks every length):
//
//   kFrame      rank 0 -> workers  the frame's parameters (camera, isovalue, timestep, image and
//                                  task geometry, schedule, optionally the look of an interactive
//                                  frame (mode, effects, diagnostic view, lights), the live
//                                  workers for static tasks).
//                                  Broadcast once per frame before any task of it.
//   kAssign     rank 0 -> worker   frame id, n, n task numbers (dynamic schedule, and tasks of a
//                                  lost worker re-issued under either schedule).
//   kResult     worker -> rank 0   one task's tiles in one gather-send: ResultHeader, the tile
//                                  numbers, then the pixels of each tile, row-major inside the
//                                  tile rectangle, in the pixel format of the frame. The header
//                                  carries the worker's cumulative counters (WorkerCounters), so
//                                  per-frame statistics need no extra round trip. A task whose
//                                  voxels could not all be read (the DSM failed: read_mark.h)
//                                  comes back flagged kResultUnreadable, with no pixels and the
//                                  reason as text after the tile numbers: the frame is dropped.
//   kReady      worker -> rank 0   the worker's store and macrocells are ready (or why not: text)
//   kPartialMc  worker -> rank 0   procedural volumes: min/max of the finest macrocell level over
//                                  the voxels this worker owns (n MinMax pairs)
//   kFullMc     rank 0 -> workers  the merged finest level (n MinMax pairs)
//   kShutdown   rank 0 -> workers  the session is over: stop and exit 0.
//   kAlive      worker -> rank 0   empty, about every 250 ms from a thread of its own
//                                  (heartbeat.h): it is not stopped (a worker waiting for a hung
//                                  owner's bricks makes no progress either, and one regenerating
//                                  its bricks in a timestep change is busy, but both still say
//                                  this; supervisor.h, timestep_change.h).
//   kWorkerLost rank 0 -> workers  u32 rank: the supervisor found that worker hung and gave up
//                                  on it; drop the connection to it, so the DSM sees its owner
//                                  gone and fills its bricks by fallback (supervisor.h).
//
// The timestep-change phase between two frames (procedural volumes, cluster/timestep_change.h):
//   kTimestep      rank 0 -> workers  phase id, the new timestep: regenerate, drop cached data
//   kTimestepMc    worker -> rank 0   phase id, timestep, the new partial finest level (MinMax[])
//   kTimestepGrid  rank 0 -> workers  phase id, the merged finest level (MinMax[])
//   kTimestepDone  worker -> rank 0   phase id, timestep, "" (grid rebuilt) or why not (text)
//
// Types are kTypeBase.. (300..); the DSM's NetTransport uses 200.. on the same Communicator.
// Pure functions and value types; thread-safe.
#pragma once

#include <bit>
#include <cstdint>
#include <cstring>
#include <optional>
#include <span>
#include <string>
#include <type_traits>
#include <vector>

#include "net/communicator.h"
#include "net/message_limits.h"
#include "render/camera.h"
#include "render/frame_spec.h"
#include "render/framebuffer.h"
#include "volume/result.h"

namespace vmdsm::cluster {

namespace msg {
inline constexpr net::MessageType kTypeBase = 300;
inline constexpr net::MessageType kFrame = kTypeBase + 0;
inline constexpr net::MessageType kAssign = kTypeBase + 1;
inline constexpr net::MessageType kResult = kTypeBase + 2;
inline constexpr net::MessageType kReady = kTypeBase + 3;
inline constexpr net::MessageType kPartialMc = kTypeBase + 4;
inline constexpr net::MessageType kFullMc = kTypeBase + 5;
inline constexpr net::MessageType kShutdown = kTypeBase + 6;
inline constexpr net::MessageType kTimestep = kTypeBase + 7;
inline constexpr net::MessageType kTimestepMc = kTypeBase + 8;
inline constexpr net::MessageType kTimestepGrid = kTypeBase + 9;
inline constexpr net::MessageType kTimestepDone = kTypeBase + 10;
inline constexpr net::MessageType kWorkerLost = kTypeBase + 11;
inline constexpr net::MessageType kAlive = kTypeBase + 12;
}  // namespace msg

// How result pixels travel: RGB floats (what an image needs), or the whole render::Pixel
// (colour, depth, normal, value, surface: EXR with aux channels and bit-identity tests).
enum class PixelFormat : uint8_t { kRgbF = 0, kFull = 1 };
size_t bytesPerPixel(PixelFormat f);
void packPixel(PixelFormat f, const render::Pixel& p, std::byte* out);
void unpackPixel(PixelFormat f, const std::byte* in, render::Pixel& p);

// What an interactive frame (the viewer) changes beyond camera, isovalue and image size; a frame
// without it renders with the run's base FrameSpec as it is (sessions).
inline constexpr uint32_t kMaxFrameLights = net::limits::kMaxFrameLights;
// Control points a look's transfer function may have on the wire (colours and opacity curve each).
inline constexpr uint32_t kMaxFrameTfPoints = 256;
struct FrameLook {
    uint8_t mode = 0;                   // render::Mode
    uint32_t effects = 0;               // render::effect bits (surface effects; kMip comes from mode)
    uint8_t view = 0;                   // render::View (the diagnostic views)
    std::vector<render::Light> lights;  // empty: the base's lights; at most kMaxFrameLights
    // MIP and DVR: the windows and DVR settings replace the base's; hi < lo keeps the base's
    // window. The transfer function (null: the base's) serves both, as in a scene file. On the
    // wire it is its colour points and opacity curve, validated again when decoded.
    double mipLo = 0, mipHi = -1;
    double dvrLo = 0, dvrHi = -1;
    double dvrStep = 0.5;
    bool dvrShading = false, dvrPreintegrated = false;
    std::shared_ptr<const render::TransferFunction> transfer;
    // Every surface (1 .. render::kMaxSurfaces; empty: the base's); the first one's isovalue is
    // the frame's, FrameParams::isovalue.
    std::vector<render::Surface> surfaces;
};

struct FrameParams {
    uint64_t frame = 0;  // sequence number of the rendering (unique per run)
    int32_t sessionFrame = 0;
    render::CameraSpec camera;
    double isovalue = 0;
    int32_t timestep = 0;
    uint32_t width = 512, height = 512, tileSize = 16, tilesPerTask = 4;
    uint8_t schedule = 0;  // Schedule
    PixelFormat pixels = PixelFormat::kRgbF;
    std::optional<FrameLook> look;  // interactive frames only
    std::vector<int32_t> workers;  // live workers (static schedule: task t -> workers[t mod n])
};

// Cumulative counters of one worker since it started; the supervisor takes differences.
struct WorkerCounters {
    uint64_t tiles = 0;          // tiles rendered
    uint64_t busyNs = 0;         // render threads' time inside render calls
    uint64_t cells = 0;          // cells visited by the renderer (page/replicated "accesses")
    uint64_t accesses = 0;       // object DSM acquires; page DSM: = cells
    uint64_t hits = 0;           // object: cache hits; page: accesses that needed no fetch
    uint64_t misses = 0;         // object: cache misses; page: units fetched
    uint64_t resident = 0;       // object: acquires of owned bricks
    uint64_t faults = 0;         // page: fault messages read; object: misses
    uint64_t fetches = 0;        // units/bricks fetched from owners
    uint64_t fetchedBytes = 0;
    uint64_t missNs = 0;         // summed miss penalty (object: miss latency; page: fault latency)
    uint64_t missCount = 0;
    uint64_t cachedBytes = 0;    // occupancy now (not cumulative)
    uint64_t evictions = 0;      // page: units dropped; object: replacements
    uint64_t fallbackFills = 0;  // bricks read from the source because the owner was gone
    uint64_t failures = 0;
    uint64_t netBytesIn = 0;     // all bytes this worker received (headers included)
    uint64_t netBytesOut = 0;
    // The worker process's resident memory (base/resident_memory.h), levels, not cumulative.
    uint64_t peakRssBytes = 0;
    uint64_t rssBytes = 0;
    uint64_t rssAnonBytes = 0;
    uint64_t rssFileBytes = 0;
    uint64_t rssShmemBytes = 0;
};
static_assert(std::is_trivially_copyable_v<WorkerCounters>);

// ResultHeader::flags.
inline constexpr uint32_t kResultUnreadable = 1;  // no pixels: a voxel of the task was unreadable
inline constexpr uint32_t kMaxResultReasonBytes = net::limits::kMaxResultReasonBytes;

struct ResultHeader {
    uint64_t frame = 0;
    uint32_t task = 0;
    uint32_t numTiles = 0;
    uint32_t pixelFormat = 0;
    uint32_t pixelBytes = 0;   // total bytes of pixels that follow the tile numbers
    uint32_t flags = 0;        // kResultUnreadable
    uint32_t reasonBytes = 0;  // text after the tile numbers (unreadable results only)
    WorkerCounters counters;
};
static_assert(std::is_trivially_copyable_v<ResultHeader>);

// Little-endian byte writer/reader (the machines are little-endian x86-64/arm64; static check).
static_assert(std::endian::native == std::endian::little);
class Writer {
public:
    template <typename T>
    void put(const T& v) {
        static_assert(std::is_trivially_copyable_v<T>);
        const auto* p = reinterpret_cast<const std::byte*>(&v);
        bytes_.insert(bytes_.end(), p, p + sizeof(T));
    }
    void putBytes(const void* data, size_t n) {
        const auto* p = static_cast<const std::byte*>(data);
        bytes_.insert(bytes_.end(), p, p + n);
    }
    std::vector<std::byte>& bytes() { return bytes_; }

private:
    std::vector<std::byte> bytes_;
};

class Reader {
public:
    explicit Reader(std::span<const std::byte> b) : b_(b) {}
    template <typename T>
    bool get(T& v) {
        static_assert(std::is_trivially_copyable_v<T>);
        if (b_.size() - pos_ < sizeof(T)) return false;
        std::memcpy(&v, b_.data() + pos_, sizeof(T));
        pos_ += sizeof(T);
        return true;
    }
    std::span<const std::byte> take(size_t n) {
        if (b_.size() - pos_ < n) return {};
        auto s = b_.subspan(pos_, n);
        pos_ += n;
        return s;
    }
    size_t remaining() const { return b_.size() - pos_; }

private:
    std::span<const std::byte> b_;
    size_t pos_ = 0;
};

std::vector<std::byte> encodeFrame(const FrameParams& p);
// Checks every field that sizes what a worker allocates (net/message_limits.h).
Result<FrameParams> decodeFrame(std::span<const std::byte> body);

// The image and task geometry of a frame against net/message_limits.h: width and height
// (kMaxImageSide), their product (kMaxImagePixels), the tile edge (kMaxTileSide), tiles per
// frame and per task, the pixels of one task (kMaxTaskPixels). Ok, or an
// ErrorCode::kInvalidArgument error naming the limit.
Status checkFrameLimits(const FrameParams& p);
// Tiles of a frame of this geometry (ceil(w / tile) · ceil(h / tile)), without overflow.
uint64_t tilesOfFrame(const FrameParams& p);

std::vector<std::byte> encodeAssign(uint64_t frame, const std::vector<uint32_t>& tasks);
struct AssignMsg {
    uint64_t frame = 0;
    std::vector<uint32_t> tasks;
};
Result<AssignMsg> decodeAssign(std::span<const std::byte> body);

// A decoded result: the header, the tile numbers and a view of the pixel bytes (valid while the
// body is).
struct ResultView {
    ResultHeader header;
    std::vector<uint32_t> tiles;
    std::span<const std::byte> pixels;
    std::string reason;  // why an unreadable result has no pixels
    bool unreadable() const { return header.flags & kResultUnreadable; }
};
Result<ResultView> decodeResult(std::span<const std::byte> body);

// Upper bounds registered with the Communicator (from net/message_limits.h).
inline constexpr uint32_t kMaxFrameBody = 64 * 1024;
inline constexpr uint32_t kMaxAssignBody = 12 + 4 * net::limits::kMaxAssignTasks;
inline constexpr uint32_t kMaxResultBody =
    uint32_t(sizeof(ResultHeader) + 4 * net::limits::kMaxTilesPerTask +
             net::limits::kMaxTaskPixels * sizeof(render::Pixel));
static_assert(kMaxResultReasonBytes <= net::limits::kMaxTaskPixels * sizeof(render::Pixel));

struct Handlers {
    net::Handler frame, assign, result, ready, partialMc, fullMc, shutdown;
    net::Handler timestep, timestepMc, timestepGrid, timestepDone;
    net::Handler workerLost, alive;
};

// The sizes of this run's messages that depend on its volume: the finest macrocell level
// (kPartialMc, kFullMc, and behind the timestep header kTimestepMc, kTimestepGrid).
struct RunMessageSizes {
    uint64_t levelBytes = 0;
};

// The timestep phase's bodies: a header (phase id, timestep) and a payload (MinMax pairs for
// kTimestepMc/kTimestepGrid, text for kTimestepDone, nothing for kTimestep).
struct TimestepMsg {
    uint64_t phase = 0;
    int32_t timestep = 0;
    std::span<const std::byte> payload;  // a view of the body
};
std::vector<std::byte> encodeTimestepMsg(uint64_t phase, int32_t timestep,
                                         std::span<const std::byte> payload = {});
Result<TimestepMsg> decodeTimestepMsg(std::span<const std::byte> body);
// Registers every type above on `comm` (both sides must), with the macrocell messages bounded
// by `sizes`. Handlers may be empty for types this rank only sends.
Status registerTypes(net::Communicator& comm, const Handlers& h, const RunMessageSizes& sizes);

}  // namespace vmdsm::cluster
