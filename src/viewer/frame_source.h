// FrameSource: what the viewer needs from a renderer, and nothing more (docs/viewer.md, "Frame
// sources"). The viewer's server, page and protocol are written against this interface only, so
// the single-node renderer and later the distributed one (supervisor + workers, any DSM mode) plug
// in by implementing it:
//
//   info()        what the data set is (dims, spacing, value range, timesteps)
//   histogram()   the value histogram drawn under the isovalue slider
//   description() one line for the page and the log ("render::TileRenderer, single node, ...")
//   render()      one frame of a ViewState, cancellable
//
// Contract for render(view, cancel):
//   * renders view.scaledWidth() × view.scaledHeight() RGB8 pixels, top row first;
//   * may be called concurrently from several threads (one per connected page); an implementation
//     that can render only one frame at a time serialises the calls itself;
//   * polls `cancel` at least once per tile (or per task batch, distributed) and, once it reads
//     true, stops as soon as it can and returns std::nullopt: a cancelled frame costs at most the
//     tiles already in flight;
//   * returns an error (naming the node/page/file) when the frame cannot be made at all;
//   * the returned Frame is owned by the caller.
// info(), histogram() and description() are immutable after construction and safe from any thread.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "viewer/view_state.h"
#include "volume/brick_layout.h"
#include "volume/result.h"
#include "volume/world_transform.h"

namespace vmdsm::volume {
class BrickedVolume;
}

namespace vmdsm::viewer {

struct DataInfo {
    std::string name;  // shown on the page (file name)
    volume::Dims3 dims{};
    std::array<double, 3> spacing{1, 1, 1};
    // The dataset's index-to-world transform (none: spacing only); the camera is in its world.
    std::optional<volume::WorldTransform> indexToWorld;
    double valueMin = 0, valueMax = 1;
    std::string voxelType;
    int timesteps = 1;
    int initialTimestep = 0;  // the timestep the first view shows (0 .. timesteps-1)
};

struct Histogram {
    double min = 0, max = 1;       // bin i covers [min + i·w, min + (i+1)·w), w = (max-min)/bins
    std::vector<uint64_t> counts;  // last bin includes max
};

// Per node and frame. A field a source cannot measure is left at its "unknown" value and the page
// shows a dash: hitRate nullopt, counters -1.
struct NodeStats {
    std::string name;               // "local", "rank 3", ...
    int64_t accesses = -1;          // voxel-cell or brick accesses this frame
    std::optional<double> hitRate;  // share of accesses served without going to another node
    int64_t faults = -1;            // page faults / cache misses this frame
    int64_t bytesIn = -1;           // bytes of volume data received this frame
    double busyMs = -1;             // time this node spent rendering this frame
};

struct FrameStats {
    double renderMs = 0;
    uint64_t rays = 0;    // primary rays
    uint64_t shadowRays = 0;
    uint64_t cells = 0;   // cells visited by all rays
    uint32_t tiles = 0;
    std::vector<NodeStats> nodes;
};

struct Frame {
    uint32_t width = 0, height = 0;
    std::vector<uint8_t> rgb;  // width·height·3 bytes, top row first
    FrameStats stats;
};

class FrameSource {
public:
    virtual ~FrameSource() = default;
    virtual const DataInfo& info() const = 0;
    virtual const Histogram& histogram() const = 0;
    virtual std::string description() const = 0;
    // See the contract above. nullopt = cancelled.
    virtual Result<std::optional<Frame>> render(const ViewState& view,
                                                const std::atomic<bool>& cancel) = 0;
};

// Helpers shared by sources.

// `bins` bins over [valueMin, valueMax] of the real voxels, sampling at most `maxSamples` voxels on
// a regular sub-lattice (exact for volumes up to that size).
Histogram computeHistogram(const volume::BrickedVolume& vol, int bins = 256,
                           uint64_t maxSamples = uint64_t(1) << 24);
// Otsu's threshold of a histogram (maximises the between-class variance): a default isovalue that
// separates material from background on most scans.
double otsuThreshold(const Histogram& h);
// A camera that frames the whole volume from a three-quarter view, the isovalue from Otsu,
// isosurface mode, no effects, width × height; DVR and MIP windows over the data range and a
// grayscale transfer function whose opacity is 0 up to the Otsu threshold and rises to 1.
ViewState defaultView(const DataInfo& info, const Histogram& h, uint32_t width, uint32_t height);
// The limits a page's ViewState must respect for this data set and these frame-size limits.
ViewLimits limitsFor(const DataInfo& info, uint32_t maxWidth, uint32_t maxHeight);

}  // namespace vmdsm::viewer
