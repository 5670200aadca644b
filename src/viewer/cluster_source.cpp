#include "viewer/cluster_source.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "viewer/tile_renderer_source.h"
#include "volume/bricked_volume.h"
#include "volume/procedural.h"
#include "volume/time_series.h"

namespace vmdsm::viewer {

namespace {
uint8_t toByte(float v) {  // as TileRendererSource
    if (!(v > 0)) return 0;  // also NaN
    if (v >= 1) return 255;
    return uint8_t(std::lround(v * 255.0f));
}
}  // namespace

Histogram computeHistogram(const volume::ProceduralVolume& vol, double valueMin, double valueMax,
                           int bins, uint64_t maxSamples) {
    Histogram out;
    out.min = valueMin;
    out.max = valueMax;
    out.counts.assign(size_t(std::max(1, bins)), 0);
    const auto& d = vol.layout().dims();
    uint64_t stride = 1;
    while ((d[0] / stride + 1) * (d[1] / stride + 1) * (d[2] / stride + 1) > maxSamples) ++stride;
    const double range = out.max - out.min;
    const double perBin = range > 0 ? double(out.counts.size()) / range : 0.0;
    const auto last = int64_t(out.counts.size()) - 1;
    // Offset by half a stride so the lattice does not sit on the volume's faces only.
    const uint64_t off = stride / 2;
    for (uint64_t x = off; x < d[0]; x += stride)
        for (uint64_t y = off; y < d[1]; y += stride)
            for (uint64_t z = off; z < d[2]; z += stride) {
                const auto b = int64_t((vol.voxel(x, y, z) - out.min) * perBin);
                ++out.counts[size_t(std::clamp<int64_t>(b, 0, last))];
            }
    return out;
}

Result<std::unique_ptr<ClusterFrameSource>> ClusterFrameSource::create(
    std::shared_ptr<cluster::InteractiveFeed> feed, const cluster::VolumeSource& volume,
    std::string description, std::chrono::milliseconds timeout) {
    auto fv = feed->waitStarted(timeout);
    if (!fv) return fv.error();
    std::unique_ptr<ClusterFrameSource> s(new ClusterFrameSource());
    s->feed_ = std::move(feed);
    s->description_ = std::move(description);
    const cluster::SessionVolume& v = fv->volume;
    DataInfo& info = s->info_;
    info.dims = v.dims;
    info.spacing = v.spacing;
    info.indexToWorld = v.indexToWorld;
    info.valueMin = v.valueMin;
    info.valueMax = v.valueMax;
    info.voxelType = fv->voxelType;
    info.timesteps = std::max(1, fv->timesteps);
    s->timestep_ = v.timestep;
    // A time-varying run starts at its own timestep, not at 0 (no switch before the first frame).
    if (info.timesteps > 1) info.initialTimestep = std::clamp(v.timestep, 0, info.timesteps - 1);
    if (volume.gen) {
        info.name = volume.describe();
        auto pv = volume::ProceduralVolume::create(*volume.gen);
        if (!pv) return fail("histogram: ", pv.message());
        s->histogram_ = computeHistogram(**pv, v.valueMin, v.valueMax);
    } else {
        info.name = std::filesystem::path(volume.file).filename().string();
        std::string file = volume.file;  // a time series: the step it starts from
        if (volume::TimeSeries::isSeries(file)) {
            auto ts = volume::TimeSeries::open(file);
            if (!ts) return ts.error();
            file = ts->stepPath(ts->stepAtOrBefore(volume.timestep));
        }
        auto bv = volume::BrickedVolume::open(file);
        if (!bv) return bv.error();
        s->histogram_ = viewer::computeHistogram(*bv);
    }
    for (int a = 0; a < 3; ++a)
        if (info.dims[a] < 2)
            return fail(info.name, ": the viewer needs at least 2 voxels on every axis");
    return s;
}

render::FrameSpec ClusterFrameSource::baseSpec(const ViewState& initial) {
    return TileRendererSource::fromView(initial);
}

cluster::FrameJob ClusterFrameSource::jobFor(const ViewState& view) {
    const render::FrameSpec s = TileRendererSource::fromView(view);
    cluster::FrameJob j;
    j.frame.camera = s.camera;
    j.frame.isovalue = view.isovalue;
    j.frame.timestep = view.timestep;
    j.width = uint32_t(s.width);
    j.height = uint32_t(s.height);
    cluster::FrameLook look;
    look.mode = uint8_t(s.mode);
    look.effects = s.effects;
    look.view = uint8_t(s.view);
    look.lights = s.lights;
    look.mipLo = s.mip.lo;
    look.mipHi = s.mip.hi;
    look.dvrLo = s.dvr.lo;
    look.dvrHi = s.dvr.hi;
    look.dvrStep = s.dvr.step;
    look.dvrShading = s.dvr.shading;
    look.dvrPreintegrated = s.dvr.preintegrated;
    look.transfer = s.dvr.transfer;
    look.surfaces = s.surfaces;
    j.look = std::move(look);
    return j;
}

std::vector<NodeStats> ClusterFrameSource::nodeStats(const cluster::FrameDone& done) {
    std::vector<NodeStats> out;
    const auto& per = done.record.perWorker;
    for (size_t i = 0; i < per.size(); ++i) {
        const cluster::WorkerCounters& c = per[i];
        NodeStats n;
        const int rank = i < done.ranks.size() ? done.ranks[i] : int(i) + 1;
        n.name = rank == 0 && per.size() == 1 ? "local" : "rank " + std::to_string(rank);
        n.accesses = int64_t(c.accesses);
        if (c.hits + c.misses > 0) n.hitRate = double(c.hits) / double(c.hits + c.misses);
        n.faults = int64_t(c.faults);
        n.bytesIn = int64_t(c.fetchedBytes);
        n.busyMs = double(c.busyNs) / 1e6 / double(std::max(1u, done.threadsPerWorker));
        out.push_back(std::move(n));
    }
    return out;
}

Result<std::optional<Frame>> ClusterFrameSource::render(const ViewState& view,
                                                        const std::atomic<bool>& cancel) {
    cluster::FrameJob job = jobFor(view);
    // One timestep: the page's slider is hidden and its 0 means the volume's own timestep.
    if (info_.timesteps == 1) job.frame.timestep = timestep_;
    auto done = feed_->render(std::move(job), cancel);
    if (!done) return fail("render: ", done.message());
    if (!done->has_value()) return std::optional<Frame>{};
    cluster::FrameDone& d = **done;
    Frame f;
    f.width = uint32_t(d.image.width());
    f.height = uint32_t(d.image.height());
    f.rgb.resize(size_t(f.width) * f.height * 3);
    const auto& px = d.image.pixels();
    for (size_t i = 0; i < px.size(); ++i)
        for (int c = 0; c < 3; ++c) f.rgb[i * 3 + size_t(c)] = toByte(px[i].rgb[c]);
    f.stats.renderMs = d.record.seconds * 1000.0;
    f.stats.tiles = uint32_t(d.record.tiles);
    for (const auto& c : d.record.perWorker) f.stats.cells += c.cells;
    f.stats.nodes = nodeStats(d);
    return std::optional<Frame>(std::move(f));
}

}  // namespace vmdsm::viewer
