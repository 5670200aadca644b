// TileRenderer<A>: renders image tiles of one frame on one thread, reading voxels through the
// access policy A (volume/voxel_access.h). The entry point for every DSM mode:
//
//     render::TileRenderer<MyAccess> r(frame, access);   // picks the effects specialisation
//     r.render(frame.tile(i), framebuffer);              // once per tile, any order
//     stats.counters += r.counters();
//
// or, for a whole frame on a RenderThreadPool with one policy per thread:
//
//     auto stats = render::renderFrame<MyAccess>(pool, frame,
//                      [&](unsigned thread) { return MyAccess(...); }, framebuffer);
//
// Specialisation ("simulate only the effects a scene calls for"): the per-pixel code is
// TileKernel<A, E>, a template over the effects bitmask E; the constructor (and setFrame) choose
// the instantiation once, through a function pointer, from frame.effects(). In a kernel without
// kShadows the shadow code does not exist: RenderCounters::shadowRays stays zero. The method and
// the diagnostic view stay run-time choices (one predictable branch per cell / per pixel).
//
// Transparent surfaces (kTransparent, implied by a surface's opacity below 1): the primary ray
// lists every crossing of every surface in ray order (Traverser::crossings), until its opacity
// reaches FrameSpec::surfaceEarlyTermination; then each is shaded as an opaque hit would be
// (its colour clamped, as an opaque pixel's) and composited front to back over the background:
// C = Σ T_i·a_i·c_i + T_n·background, T_i = Π_{j<i} (1 - a_j). Crossings are collected before
// they are shaded because shading casts shadow rays through the same traverser. Shadows: the
// light is scaled by the transmittance Π (1 - a) of the crossings between the point and the
// light (an opaque surface: 0), the shadow ray stopping at the same threshold. Without
// kTransparent none of this exists: the first crossing wins, as it always did (and one opaque
// surface in the transparent kernel gives that pixel bitwise: 1·c + 0·background).
//
// Antialiasing (FrameSpec::samplesPerPixel = N > 1): N rays per pixel at correlated
// multi-jittered positions fixed per pixel (pixel_samples.h), their colours averaged; the pixel's
// depth, normal, value and surface are its first sample's that hit. N = 1 is the single ray
// through the spec's pixel offset, as before.
//
// Determinism: a pixel depends only on the frame and its own coordinates, never on the thread,
// the tile order or the policy's batching, so images are identical for any thread count; the
// counters are sums of per-pixel counts (the Access Many counters depend on batching, by design).
//
// Ownership and threads: a TileRenderer belongs to one thread; it borrows the frame context and
// the policy (both must outlive it) and owns its counters and scratch buffers. Several renderers
// may write disjoint tiles of one Framebuffer concurrently. Not copyable or movable (the
// traverser refers to its members).
#pragma once

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <optional>
#include <vector>

#include <time.h>

#include "render/counters.h"
#include "render/diagnostics.h"
#include "render/frame_spec.h"
#include "render/framebuffer.h"
#include "render/packet.h"
#include "render/pixel_samples.h"
#include "render/thread_pool.h"
#include "render/traversal.h"
#include "volume/voxel_access.h"

namespace vmdsm::render {

template <volume::VoxelAccess A, Effects E>
struct TileKernel;

template <volume::VoxelAccess A>
class TileRenderer {
public:
    TileRenderer(const FrameContext& frame, A& access)
        : access_(access), traverser_(setup_, access, counters_, scratch_) {
        setFrame(frame);
    }
    TileRenderer(const TileRenderer&) = delete;
    TileRenderer& operator=(const TileRenderer&) = delete;

    // Binds another frame (same policy), keeping the buffers; re-dispatches the effects.
    void setFrame(const FrameContext& frame);

    // Renders the tile's pixels that `out` covers.
    void render(const Tile& tile, Framebuffer& out) { renderTile_(*this, tile, out); }
    // One pixel, as render() would produce it.
    Pixel renderPixel(int x, int y) { return renderPixel_(*this, x, y); }

    // Direct ray queries on the frame's volume (benchmarks, tests). Not counted as primary rays.
    Traverser<A>& traverser() { return traverser_; }

    const FrameContext& frame() const { return *frame_; }
    const RenderCounters& counters() const { return counters_; }
    void resetCounters() { counters_ = {}; }
    Effects effects() const { return effects_; }

private:
    template <volume::VoxelAccess, Effects>
    friend struct TileKernel;
    template <Effects E>
    void bind();

    const FrameContext* frame_ = nullptr;
    A& access_;
    TraversalSetup setup_;
    RenderCounters counters_;
    TraversalScratch scratch_;
    Traverser<A> traverser_;  // refers to setup_, counters_ and scratch_
    std::vector<Crossing> crossings_;  // transparent surfaces: one primary ray's, reused
    Effects effects_ = 0;
    void (*renderTile_)(TileRenderer&, const Tile&, Framebuffer&) = nullptr;
    Pixel (*renderPixel_)(TileRenderer&, int, int) = nullptr;
};

struct FrameStats {
    double seconds = 0;     // wall time of the frame
    double cpuSeconds = 0;  // CPU time of the render threads, summed (meaningful on a busy machine)
    RenderCounters counters;
    int tiles = 0;
    unsigned threads = 0;
    std::vector<int> tilesPerThread;  // how the dynamic assignment went (varies run to run)
};

// Renders every tile of `frame` into `out` (which must cover the image) on the pool's threads.
// makeAccess(thread) builds thread `thread`'s policy (returned by value) inside that thread.
template <volume::VoxelAccess A, class MakeAccess>
Result<FrameStats> renderFrame(RenderThreadPool& pool, const FrameContext& frame,
                               MakeAccess&& makeAccess, Framebuffer& out);

// ---- implementation ------------------------------------------------------------------------

template <volume::VoxelAccess A, Effects E>
struct TileKernel {
    static_assert(validEffects(E));
    static constexpr bool kMip = (E & effect::kMip) != 0;
    static constexpr bool kDvr = (E & effect::kDvr) != 0;
    static constexpr bool kTransparent = (E & effect::kTransparent) != 0;

    // DVR's sample shading (dvrCell): Lambert by the gradient with the frame's lights, two-sided,
    // when E has kGradientShading; else the transfer function's colour as it is.
    struct DvrShade {
        static constexpr bool kShade = (E & effect::kGradientShading) != 0;
        const FrameContext& f;
        Vec3 operator()(const double c[8], const double p[3], const CellStep& st,
                        const Vec3& color) const {
            double g[3];
            trilinearGradient(c, p, g);
            const std::array<double, 3>& sp = f.volume().spacing;
            const Vec3 gw(g[0] / sp[0], g[1] / sp[1], g[2] / sp[2]);
            const double len = std::sqrt(gw.x * gw.x + gw.y * gw.y + gw.z * gw.z);
            const FrameSpec& spec = f.spec();
            if (!(len > 1e-12)) return color * (spec.ambient + spec.diffuse);  // flat: fully lit
            const Vec3 n = -gw / len;
            const volume::Dims3& o = f.volume().origin;
            const Vec3 pos((double(o[0]) + double(st.cell[0]) + p[0]) * sp[0],
                           (double(o[1]) + double(st.cell[1]) + p[1]) * sp[1],
                           (double(o[2]) + double(st.cell[2]) + p[2]) * sp[2]);
            Vec3 light = Vec3(spec.ambient);
            for (const FrameContext::LightVec& l : f.lights()) {
                Vec3 L = l.dir;
                if (l.type == LightType::kPoint) {
                    const Vec3 v = l.pos - pos;
                    const double d = std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
                    if (!(d > 0)) continue;
                    L = v / d;
                }
                light += l.radiance * (spec.diffuse * std::abs(n.x * L.x + n.y * L.y + n.z * L.z));
            }
            return color * light;
        }
    };

    static void renderTile(TileRenderer<A>& r, const Tile& tile, Framebuffer& out) {
        const int x0 = std::max(tile.x0, out.originX()), x1 = std::min(tile.x1, out.originX() + out.width());
        const int y0 = std::max(tile.y0, out.originY()), y1 = std::min(tile.y1, out.originY() + out.height());
        if constexpr (!kMip) {
            if (r.frame_->spec().packets && r.frame_->spec().samplesPerPixel == 1)
                return renderTilePackets(r, tile, out, x0, x1, y0, y1);
        }
        for (int y = y0; y < y1; ++y)
            for (int x = x0; x < x1; ++x) out.at(x, y) = pixel(r, x, y, tile);
    }

    // The packet path (packet.h): 4×2 pixel blocks of the tile in row-major order, the box test
    // 8 rays at a time; rays that miss the box are background (what pixel() gives them, with the
    // same counters), the others go through pixel() as in the scalar path.
    static void renderTilePackets(TileRenderer<A>& r, const Tile& tile, Framebuffer& out, int x0,
                                  int x1, int y0, int y1) {
        const FrameContext& f = *r.frame_;
        const volume::Dims3& dims = f.volume().dims();
        if (dims[0] < 2 || dims[1] < 2 || dims[2] < 2) {  // no cells: begin() decides every ray
            for (int y = y0; y < y1; ++y)
                for (int x = x0; x < x1; ++x) out.at(x, y) = pixel(r, x, y, tile);
            return;
        }
        PacketBox box;
        for (int a = 0; a < 3; ++a) {
            box.invSpacing[a] = r.setup_.invSpacing[a];
            box.origin[a] = double(r.setup_.origin[a]);
            box.hi[a] = double(dims[a] - 1);
        }
        Pixel miss;
        setColor(miss, f.spec().background);
        RayPacket pk;
        int px[kPacketWidth], py[kPacketWidth];
        for (int by = y0; by < y1; by += kPacketRows)
            for (int bx = x0; bx < x1; bx += kPacketCols) {
                pk.n = 0;
                for (int y = by; y < std::min(by + kPacketRows, y1); ++y)
                    for (int x = bx; x < std::min(bx + kPacketCols, x1); ++x) {
                        px[pk.n] = x;
                        py[pk.n] = y;
                        pk.set(pk.n++, f.primaryRay(x, y));
                    }
                for (int i = pk.n; i < kPacketWidth; ++i) pk.set(i, f.primaryRay(px[0], py[0]));
                const unsigned trace = packetBoxMask(pk, box);
                for (int i = 0; i < pk.n; ++i) {
                    if (trace & (1u << i)) {
                        out.at(px[i], py[i]) = pixel(r, px[i], py[i], tile);
                    } else {
                        ++r.counters_.primaryRays;
                        out.at(px[i], py[i]) = miss;
                    }
                }
            }
    }

    static Pixel renderPixel(TileRenderer<A>& r, int x, int y) {
        const FrameContext& f = *r.frame_;
        const int ts = f.spec().tileSize;
        return pixel(r, x, y, f.tile((y / ts) * f.tilesX() + x / ts));
    }

    // To display range. A NaN stays NaN (tests look for them; shading must not make any).
    static Vec3 clampColor(Vec3 c) {
        for (int i = 0; i < 3; ++i) c[i] = std::clamp(c[i], 0.0, 1.0);
        return c;
    }

    static void setColor(Pixel& px, const Vec3& c) {
        for (int i = 0; i < 3; ++i) px.rgb[i] = float(c[i]);
    }

    static Vec3 brickHueAt(const FrameContext& f, const Vec3& voxel) {
        uint64_t b[3];
        const volume::Dims3& dims = f.volume().dims();
        for (int a = 0; a < 3; ++a) {
            const double hi = double(f.volume().origin[a] + dims[a] - 1);
            const double v = std::clamp(std::floor(voxel[a]), 0.0, hi);
            b[a] = uint64_t(v) / std::max<uint64_t>(1, f.volume().brickEdge);
        }
        return brickColor(b[0], b[1], b[2]);
    }

    static Pixel pixel(TileRenderer<A>& r, int x, int y, const Tile& tile) {
        const FrameContext& f = *r.frame_;
        const int n = f.spec().samplesPerPixel;
        if (n == 1) return pixelRay(r, f.primaryRay(x, y), tile);
        double sum[3] = {0, 0, 0};
        Pixel out;
        bool aux = false;
        for (int s = 0; s < n; ++s) {
            const PixelOffset o = pixelSample(uint32_t(s), uint32_t(n), x, y);
            const Pixel p = pixelRay(r, f.camera().ray(x + o.x, y + o.y), tile);
            for (int i = 0; i < 3; ++i) sum[i] += double(p.rgb[i]);
            if (s == 0 || (!aux && p.hit())) {
                out = p;
                aux = p.hit();
            }
        }
        for (int i = 0; i < 3; ++i) out.rgb[i] = float(sum[i] / double(n));
        return out;
    }

    static Pixel pixelRay(TileRenderer<A>& r, const Ray& ray, const Tile& tile) {
        const FrameContext& f = *r.frame_;
        const FrameSpec& spec = f.spec();
        ++r.counters_.primaryRays;
        Pixel px;
        setColor(px, spec.background);
        const bool tilesView = spec.view == View::kTiles || spec.view == View::kTilesBricks;
        const bool bricksView = spec.view == View::kBricks || spec.view == View::kTilesBricks;
        const double tileLight = tilesView ? tileBrightness(tile.tx, tile.ty) : 1.0;

        if constexpr (kDvr) {
            DvrShade shade{f};
            auto acc = r.traverser_.composite(ray, shade);
            if (!acc) return px;
            if (acc->alpha > 0) {
                ++r.counters_.hits;
                px.depth = acc->tFirst;
                px.value = float(acc->valueFirst);
                px.surface = 0;
            }
            Vec3 c = acc->color + spec.background * (1.0 - acc->alpha);
            if (bricksView && acc->alpha > 0) {
                const Vec3 at = ray.origin + ray.dir * acc->tFirst;
                const std::array<double, 3>& sp = f.volume().spacing;
                c = brickHueAt(f, Vec3(at.x / sp[0], at.y / sp[1], at.z / sp[2])) * acc->alpha +
                    spec.background * (1.0 - acc->alpha);
            }
            setColor(px, clampColor(c * tileLight));
            return px;
        } else if constexpr (kMip) {
            auto m = r.traverser_.maximum(ray);
            if (!m) return px;
            ++r.counters_.hits;
            const double g = std::clamp((m->value - f.mipLo()) / (f.mipHi() - f.mipLo()), 0.0, 1.0);
            Vec3 c = spec.mip.color * g;
            if (spec.mip.transfer) {
                const double a = spec.mip.transfer->opacity(g);
                c = spec.mip.transfer->color(g) * a + spec.background * (1.0 - a);
            }
            if (bricksView) c = brickHueAt(f, m->voxel) * g;
            setColor(px, clampColor(c * tileLight));
            px.depth = m->t;
            px.value = float(m->value);
            px.surface = 0;
            return px;
        } else if constexpr (kTransparent) {
            std::vector<Crossing>& xs = r.crossings_;
            xs.clear();
            double T = 1;
            const double stopT = 1.0 - spec.surfaceEarlyTermination;
            r.traverser_.crossings(ray, 0.0, std::numeric_limits<double>::infinity(),
                                   [&](const Crossing& c) {
                                       ++r.counters_.surfaceCrossings;
                                       const double a = spec.surfaces[size_t(c.surface)].opacity;
                                       if (!(a > 0)) return true;  // invisible: nothing to shade
                                       xs.push_back(c);
                                       T *= 1.0 - a;
                                       return T > stopT;
                                   });
            if (xs.empty()) return px;
            ++r.counters_.hits;
            setHit(px, f, xs[0]);
            Vec3 c(0.0);
            T = 1;
            for (const Crossing& h : xs) {
                const double a = spec.surfaces[size_t(h.surface)].opacity;
                c += surfaceColor(r, ray, h, bricksView, tileLight) * (T * a);
                T *= 1.0 - a;
            }
            c += spec.background * T;
            setColor(px, clampColor(c));
            return px;
        } else {
            auto hit = r.traverser_.first(ray);
            if (!hit) return px;
            ++r.counters_.hits;
            setHit(px, f, *hit);
            setColor(px, surfaceColor(r, ray, *hit, bricksView, tileLight));
            return px;
        }
    }

    static void setHit(Pixel& px, const FrameContext& f, const Crossing& hit) {
        px.depth = hit.t;
        px.value = float(f.spec().surfaces[size_t(hit.surface)].isovalue);
        px.surface = hit.surface;
        const Vec3 n = f.normalToWorld(hit.normal);
        for (int i = 0; i < 3; ++i) px.normal[i] = float(n[i]);
    }

    // An opaque hit's colour, clamped to display range (the normal view: the normal as colour).
    static Vec3 surfaceColor(TileRenderer<A>& r, const Ray& ray, const Crossing& hit,
                             bool bricksView, double tileLight) {
        if (r.frame_->spec().view == View::kNormal)
            return clampColor(Vec3(0.5) + 0.5 * r.frame_->normalToWorld(hit.normal));
        return clampColor(shade(r, ray, hit, bricksView) * tileLight);
    }

    // Transparent surfaces: the fraction of light that passes the crossings of `ray` in
    // [0, tmax], Π (1 - opacity); stops (as primary rays do) once it is at most
    // 1 - surfaceEarlyTermination, and at once behind an opaque surface.
    static double transmittance(TileRenderer<A>& r, const Ray& ray, double tmax) {
        const FrameSpec& spec = r.frame_->spec();
        const double stopT = 1.0 - spec.surfaceEarlyTermination;
        double T = 1;
        r.traverser_.crossings(ray, 0.0, tmax, [&](const Crossing& c) {
            T *= 1.0 - spec.surfaces[size_t(c.surface)].opacity;
            return T > stopT && T > 0;
        });
        return T;
    }

    // Lambertian (always), then Phong highlights, hard shadows and depth cueing as E says.
    static Vec3 shade(TileRenderer<A>& r, const Ray& ray, const Crossing& hit, bool bricksView) {
        const FrameContext& f = *r.frame_;
        const FrameSpec& spec = f.spec();
        Vec3 n = hit.normal;
        if (n.x * ray.dir.x + n.y * ray.dir.y + n.z * ray.dir.z > 0) n = -n;  // two-sided
        const Vec3 base =
            bricksView ? brickHueAt(f, hit.voxel) : spec.surfaces[size_t(hit.surface)].color;
        const std::array<double, 3>& sp = f.volume().spacing;
        const Vec3 pos(hit.voxel.x * sp[0], hit.voxel.y * sp[1], hit.voxel.z * sp[2]);
        Vec3 c = base * spec.ambient;
        for (const FrameContext::LightVec& l : f.lights()) {
            Vec3 L = l.dir;
            double dist = std::numeric_limits<double>::infinity();
            if (l.type == LightType::kPoint) {
                const Vec3 v = l.pos - pos;
                dist = std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
                if (!(dist > 0)) continue;
                L = v / dist;
            }
            const double ndl = n.x * L.x + n.y * L.y + n.z * L.z;
            if (!(ndl > 0)) continue;
            [[maybe_unused]] double pass = 1;  // transparent shadows: the light's transmittance
            if constexpr ((E & effect::kShadows) != 0) {
                ++r.counters_.shadowRays;
                const double bias = f.shadowBiasWorld();
                const Ray shadow{pos + n * bias, L};
                if constexpr (kTransparent) {
                    pass = transmittance(r, shadow, dist - bias);
                    if (!(pass > 0)) continue;
                } else if (r.traverser_.first(shadow, 0.0, dist - bias)) {
                    continue;
                }
            }
            if constexpr (kTransparent)
                c += base * l.radiance * (spec.diffuse * ndl * pass);
            else
                c += base * l.radiance * (spec.diffuse * ndl);
            if constexpr ((E & effect::kPhong) != 0) {
                const Vec3 R = n * (2.0 * ndl) - L;
                const double rv = -(R.x * ray.dir.x + R.y * ray.dir.y + R.z * ray.dir.z);
                if constexpr (kTransparent) {
                    if (rv > 0)
                        c += l.radiance *
                             (spec.phong.specular * std::pow(rv, spec.phong.shininess) * pass);
                } else if (rv > 0) {
                    c += l.radiance * (spec.phong.specular * std::pow(rv, spec.phong.shininess));
                }
            }
        }
        if constexpr ((E & effect::kDepthCue) != 0) {
            const double span = f.cueEnd() - f.cueStart();
            const double w =
                std::clamp(span > 0 ? (hit.t - f.cueStart()) / span : 1.0, 0.0, 1.0) *
                spec.depthCue.strength;
            c = c * (1.0 - w) + f.cueColor() * w;
        }
        return c;
    }
};

template <volume::VoxelAccess A>
template <Effects E>
void TileRenderer<A>::bind() {
    renderTile_ = &TileKernel<A, E>::renderTile;
    renderPixel_ = &TileKernel<A, E>::renderPixel;
    effects_ = E;
}

template <volume::VoxelAccess A>
void TileRenderer<A>::setFrame(const FrameContext& frame) {
    frame_ = &frame;
    setup_ = TraversalSetup::from(frame);
    if constexpr (A::kBatched) scratch_.reserve(setup_.batchCapacity);
    using namespace effect;
    switch (frame.effects()) {
        case kNone: bind<kNone>(); break;
        case kPhong: bind<kPhong>(); break;
        case kShadows: bind<kShadows>(); break;
        case kPhong | kShadows: bind<kPhong | kShadows>(); break;
        case kDepthCue: bind<kDepthCue>(); break;
        case kPhong | kDepthCue: bind<kPhong | kDepthCue>(); break;
        case kShadows | kDepthCue: bind<kShadows | kDepthCue>(); break;
        case kPhong | kShadows | kDepthCue: bind<kPhong | kShadows | kDepthCue>(); break;
        case kMip: bind<kMip>(); break;
        case kDvr: bind<kDvr>(); break;
        case kDvr | kGradientShading: bind<kDvr | kGradientShading>(); break;
        case kTransparent: bind<kTransparent>(); break;
        case kTransparent | kPhong: bind<kTransparent | kPhong>(); break;
        case kTransparent | kShadows: bind<kTransparent | kShadows>(); break;
        case kTransparent | kPhong | kShadows: bind<kTransparent | kPhong | kShadows>(); break;
        case kTransparent | kDepthCue: bind<kTransparent | kDepthCue>(); break;
        case kTransparent | kPhong | kDepthCue: bind<kTransparent | kPhong | kDepthCue>(); break;
        case kTransparent | kShadows | kDepthCue: bind<kTransparent | kShadows | kDepthCue>(); break;
        case kTransparent | kPhong | kShadows | kDepthCue:
            bind<kTransparent | kPhong | kShadows | kDepthCue>();
            break;
        default: bind<kNone>(); break;  // FrameContext::create rejects other sets
    }
}

template <volume::VoxelAccess A, class MakeAccess>
Result<FrameStats> renderFrame(RenderThreadPool& pool, const FrameContext& frame,
                               MakeAccess&& makeAccess, Framebuffer& out) {
    const FrameSpec& spec = frame.spec();
    if (out.originX() > 0 || out.originY() > 0 || out.width() + out.originX() < spec.width ||
        out.height() + out.originY() < spec.height)
        return fail("renderFrame: the framebuffer (", out.width(), "x", out.height(),
                    ") does not cover the ", spec.width, "x", spec.height, " image");
    if (!pool.running()) return fail("renderFrame: the render thread pool is not running");
    const unsigned n = pool.size();
    std::vector<RenderCounters> counters(n);
    std::vector<int> tiles(n, 0);
    std::vector<double> cpu(n, 0.0);
    auto threadCpu = [] {
        timespec ts{};
        clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
        return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
    };
    std::atomic<int> next{0};
    const int numTiles = frame.numTiles();
    const auto t0 = std::chrono::steady_clock::now();
    Status st = pool.runOnAll([&](unsigned thread) {
        const double c0 = threadCpu();
        A access = makeAccess(thread);
        TileRenderer<A> r(frame, access);
        for (int i; (i = next.fetch_add(1, std::memory_order_relaxed)) < numTiles;) {
            r.render(frame.tile(i), out);
            ++tiles[thread];
        }
        counters[thread] = r.counters();
        cpu[thread] = threadCpu() - c0;
    });
    const auto t1 = std::chrono::steady_clock::now();
    if (!st.ok()) return st.error();
    FrameStats stats;
    stats.seconds = std::chrono::duration<double>(t1 - t0).count();
    for (const RenderCounters& c : counters) stats.counters += c;
    for (double c : cpu) stats.cpuSeconds += c;
    stats.tiles = numTiles;
    stats.threads = n;
    stats.tilesPerThread = tiles;
    return stats;
}

}  // namespace vmdsm::render
