#include "viewer/tile_renderer_source.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>

#include <glm/geometric.hpp>

#include "render/framebuffer.h"
#include "cluster/render_instances.h"
#include "volume/voxel_access.h"

namespace vmdsm::viewer {

namespace {

render::Vec3 toVec(const Vec3& v) { return {v[0], v[1], v[2]}; }

uint8_t toByte(float v) {
    if (!(v > 0)) return 0;  // also NaN
    if (v >= 1) return 255;
    return uint8_t(std::lround(v * 255.0f));
}

template <typename T>
Result<std::optional<Frame>> renderWith(const volume::BrickedVolume& vol, const render::FrameContext& ctx,
                                        render::RenderThreadPool& pool, const std::atomic<bool>& cancel) {
    const auto t0 = std::chrono::steady_clock::now();
    const render::FrameSpec& spec = ctx.spec();
    render::Framebuffer fb(spec.width, spec.height);
    const unsigned n = pool.size();
    std::vector<render::RenderCounters> counters(n);
    std::atomic<int> next{0};
    std::atomic<bool> stopped{false};
    const int numTiles = ctx.numTiles();
    Status st = pool.runOnAll([&](unsigned thread) {
        volume::PointerAccess<T> access(vol.layout(), vol.data());
        render::TileRenderer<volume::PointerAccess<T>> r(ctx, access);
        for (;;) {
            if (cancel.load(std::memory_order_relaxed)) {  // checked per tile
                stopped.store(true, std::memory_order_relaxed);
                break;
            }
            const int i = next.fetch_add(1, std::memory_order_relaxed);
            if (i >= numTiles) break;
            r.render(ctx.tile(i), fb);
        }
        counters[thread] = r.counters();
    });
    if (!st.ok()) return fail("render: ", st.message());
    if (stopped.load() || cancel.load()) return std::optional<Frame>{};

    Frame f;
    f.width = uint32_t(spec.width);
    f.height = uint32_t(spec.height);
    f.rgb.resize(size_t(f.width) * f.height * 3);
    const auto& px = fb.pixels();
    for (size_t i = 0; i < px.size(); ++i)
        for (int c = 0; c < 3; ++c) f.rgb[i * 3 + size_t(c)] = toByte(px[i].rgb[c]);
    render::RenderCounters total;
    for (const auto& c : counters) total += c;
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    f.stats.renderMs = ms;
    f.stats.rays = total.primaryRays;
    f.stats.shadowRays = total.shadowRays;
    f.stats.cells = total.cellsVisited;
    f.stats.tiles = uint32_t(numTiles);
    NodeStats node;
    node.name = "local";
    node.accesses = int64_t(total.cellsVisited);  // replicated: every access is local, no hit rate
    node.busyMs = ms;
    f.stats.nodes.push_back(node);
    return std::optional<Frame>(std::move(f));
}

}  // namespace

std::optional<std::shared_ptr<const render::TransferFunction>> transferOf(const TransferState& t) {
    auto tf = render::TransferFunction::preset(t.colormap, "transfer_function.colormap");
    if (!tf) return std::nullopt;
    for (size_t i = 0; i < t.opacity.size(); ++i) {
        const auto& [x, a] = t.opacity[i];
        if (!(x >= 0 && x <= 1 && a >= 0 && a <= 1) || (i > 0 && !(x > t.opacity[i - 1].first)))
            return std::nullopt;
    }
    if (t.opacity.size() < 2 || t.opacity.front().first != 0 || t.opacity.back().first != 1)
        return std::nullopt;
    return std::make_shared<const render::TransferFunction>(tf->withOpacityCurve(t.opacity));
}

render::FrameSpec TileRendererSource::fromView(const ViewState& v) {
    render::FrameSpec s;
    s.camera.projection = render::Projection::kPerspective;
    s.camera.eye = toVec(v.camera.eye);
    s.camera.target = toVec(v.camera.target);
    s.camera.up = toVec(v.camera.up);
    s.camera.fovDeg = v.camera.fovY;
    s.width = int(v.scaledWidth());
    s.height = int(v.scaledHeight());
    switch (v.mode) {
        case RenderMode::kIsosurface: s.mode = render::Mode::kIsosurface; break;
        case RenderMode::kMip: s.mode = render::Mode::kMip; break;
        case RenderMode::kDvr: s.mode = render::Mode::kDvr; break;
    }
    // The slider's surface first, in the house colour, then the added ones in the page's order.
    s.surfaces = {render::Surface{v.isovalue, render::Vec3(0.90, 0.68, 0.44)}};
    for (const SurfaceState& f : v.surfaces) {
        render::Surface sf;
        sf.isovalue = f.isovalue;
        sf.color = render::Vec3(f.color[0], f.color[1], f.color[2]);
        s.surfaces.push_back(sf);
    }
    // A key light from above-left behind the camera (a headlight would hide every shadow) and a
    // weak one from below-right, so that the side away from the key light still shows its shape.
    const render::Vec3 f = glm::normalize(s.camera.target - s.camera.eye);
    const render::Vec3 r = glm::normalize(glm::cross(f, s.camera.up));
    const render::Vec3 u = glm::cross(r, f);
    render::Light key;
    key.type = render::LightType::kDirectional;
    key.direction = glm::normalize(f * 1.0 + r * 0.55 - u * 0.75);  // the direction the light travels
    key.intensity = 0.95;
    render::Light fill;
    fill.type = render::LightType::kDirectional;
    fill.direction = glm::normalize(f * 1.0 - r * 0.6 + u * 0.4);
    fill.intensity = 0.22;
    s.lights = {key, fill};
    s.ambient = 0.14;
    s.diffuse = 0.86;
    // The effect toggles stay in the view state while the page shows a MIP or DVR (so the way
    // back to the isosurface finds them as they were), but those modes take none of them.
    s.effects = render::effect::kNone;
    if (s.mode == render::Mode::kIsosurface) s.effects |= toEffectMask(v.effects);
    s.background = render::Vec3(0.035, 0.04, 0.052);
    s.mip.color = render::Vec3(1.0, 0.93, 0.82);
    // One transfer function for both, as in a scene file; parseViewState checked the colour map
    // and the curve, so neither can fail here (a view built in C++ that breaks the rules keeps
    // the renderer's defaults and FrameContext::create names what is wrong, if anything).
    if (auto tf = transferOf(v.transfer)) {
        s.mip.transfer = *tf;
        s.dvr.transfer = *tf;
    }
    s.mip.lo = v.mip.window.lo;
    s.mip.hi = v.mip.window.hi;
    s.dvr.lo = v.dvr.window.lo;
    s.dvr.hi = v.dvr.window.hi;
    s.dvr.step = v.dvr.step;
    s.dvr.preintegrated = v.dvr.preintegrated;
    s.dvr.shading = v.dvr.shading;
    switch (v.diagnostic) {
        case DiagnosticView::kOff: s.view = render::View::kShaded; break;
        case DiagnosticView::kTiles: s.view = render::View::kTiles; break;
        case DiagnosticView::kBricks: s.view = render::View::kBricks; break;
    }
    return s;
}

TileRendererSource::TileRendererSource(volume::BrickedVolume vol, unsigned) : vol_(std::move(vol)) {
    const auto& h = vol_.header();
    info_.name = std::filesystem::path(vol_.path()).filename().string();
    info_.dims = h.dims;
    info_.spacing = h.spacing;
    info_.indexToWorld = h.indexToWorld;
    info_.valueMin = h.valueMin;
    info_.valueMax = h.valueMax;
    info_.voxelType = std::string(volume::voxelTypeName(h.voxelType));
    info_.timesteps = 1;
    histogram_ = computeHistogram(vol_);
}

TileRendererSource::~TileRendererSource() { pool_.stop(); }

Result<std::unique_ptr<TileRendererSource>> TileRendererSource::open(const std::string& path, unsigned threads) {
    auto vol = volume::BrickedVolume::open(path);
    if (!vol) return vol.error();
    const auto& d = vol->header().dims;
    if (d[0] < 2 || d[1] < 2 || d[2] < 2)
        return fail(path, ": the viewer needs at least 2 voxels on every axis (dims ", d[0], "x", d[1], "x",
                    d[2], ")");
    const unsigned n = std::clamp(threads, 1u, render::RenderThreadPool::kMaxThreads);
    std::unique_ptr<TileRendererSource> s(new TileRendererSource(std::move(*vol), n));
    if (auto st = s->pool_.start(n); !st.ok()) return fail(path, ": render threads: ", st.message());
    return s;
}

std::string TileRendererSource::description() const {
    return "render::TileRenderer, single node, replicated (plain pointer), " + std::to_string(pool_.size()) +
           " render threads";
}

Result<std::optional<Frame>> TileRendererSource::render(const ViewState& view, const std::atomic<bool>& cancel) {
    // Another page's frame may hold the pool for seconds: wait for it in slices and give up as
    // soon as this frame is cancelled, so that a page that goes away never waits for another's.
    std::unique_lock lock(frameMutex_, std::defer_lock);
    while (!lock.try_lock_for(std::chrono::milliseconds(5)))
        if (cancel.load()) return std::optional<Frame>{};
    if (cancel.load()) return std::optional<Frame>{};
    render::VolumeView vv;
    vv.grid = &vol_.macrocells();
    vv.spacing = vol_.header().spacing;
    vv.indexToWorld = vol_.header().indexToWorld;
    vv.brickEdge = vol_.layout().brickEdge();
    vv.valueMin = vol_.header().valueMin;
    vv.valueMax = vol_.header().valueMax;
    auto ctx = render::FrameContext::create(fromView(view), vv);
    if (!ctx) return fail("render: ", ctx.message());
    return volume::dispatchVoxel(vol_.header().voxelType, [&](auto tag) {
        using T = decltype(tag);
        return renderWith<T>(vol_, *ctx, pool_, cancel);
    });
}

}  // namespace vmdsm::viewer
