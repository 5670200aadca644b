// Whole frames: determinism across thread counts, the effects specialisation and its counters,
// MIP against an oracle, the diagnostic views, image output, the thread pool.
#include <gtest/gtest.h>
#include <pthread.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <random>
#include <set>
#include <stdexcept>

#include "oracle.h"
#include "render/image_io.h"
#include "render/tile_renderer.h"
#include "test_volumes.h"
#include "testutil/files.h"

namespace vmdsm::render {
namespace {

using testing::MemVolume;
using volume::PointerAccess;
namespace fs = std::filesystem;

// A blobby scene: two spheres (distance-like field, high inside) and a slab, on 40×36×44.
std::unique_ptr<MemVolume> blobs() {
    return MemVolume::make({40, 36, 44}, [](uint64_t x, uint64_t y, uint64_t z) {
        auto ball = [&](double cx, double cy, double cz, double r) {
            const double dx = double(x) - cx, dy = double(y) - cy, dz = double(z) - cz;
            return r - std::sqrt(dx * dx + dy * dy + dz * dz);
        };
        double v = std::max(ball(14, 16, 20, 9), ball(27, 20, 25, 7));
        v = std::max(v, 3.0 - std::abs(double(z) - 6));  // a slab under them (a shadow catcher)
        return float(v);
    });
}

FrameSpec blobSpec() {
    FrameSpec s;
    s.width = 96;
    s.height = 80;
    s.tileSize = 16;
    s.camera.eye = {20, -45, 45};
    s.camera.target = {20, 18, 18};
    s.camera.up = {0, 0, 1};
    s.camera.fovDeg = 45;
    s.surfaces = {Surface{0.0, Vec3(0.9, 0.8, 0.6)}, Surface{-2.0, Vec3(0.3, 0.5, 0.9)}};
    s.lights = {Light{LightType::kDirectional, Vec3(0.3, 0.6, -1.0), Vec3(0.0), Vec3(1.0), 1.0},
                Light{LightType::kPoint, Vec3(0.0), Vec3(5, 10, 60), Vec3(1, 0.9, 0.8), 0.6}};
    s.background = {0.1, 0.1, 0.15};
    return s;
}

Result<FrameStats> renderWith(const FrameContext& ctx, const MemVolume& vol, unsigned threads,
                              Framebuffer& fb) {
    RenderThreadPool pool("rtest");
    if (Status st = pool.start(threads); !st.ok()) return st.error();
    return renderFrame<PointerAccess<float>>(pool, ctx, [&](unsigned) { return vol.access(); }, fb);
}

TEST(Render, IdenticalImagesForAnyThreadCount) {
    auto vol = blobs();
    FrameSpec spec = blobSpec();
    spec.effects = effect::kPhong | effect::kShadows | effect::kDepthCue;
    auto ctx = FrameContext::create(spec, vol->view());
    ASSERT_TRUE(ctx.ok()) << ctx.message();
    Framebuffer ref(spec.width, spec.height);
    auto s1 = renderWith(*ctx, *vol, 1, ref);
    ASSERT_TRUE(s1.ok()) << s1.message();
    EXPECT_TRUE(ref.allFinite());
    EXPECT_GT(s1->counters.hits, 1000u);
    for (unsigned n : {2u, 3u, 8u}) {
        Framebuffer fb(spec.width, spec.height);
        auto s = renderWith(*ctx, *vol, n, fb);
        ASSERT_TRUE(s.ok()) << s.message();
        EXPECT_TRUE(fb.identical(ref)) << n << " threads";
        EXPECT_EQ(s->counters, s1->counters) << n << " threads";
        int tiles = 0;
        for (int t : s->tilesPerThread) tiles += t;
        EXPECT_EQ(tiles, ctx->numTiles());
    }
    // Tile by tile on one renderer, in reverse order, into tile-sized buffers: the same pixels.
    auto acc = vol->access();
    TileRenderer<PointerAccess<float>> r(*ctx, acc);
    Framebuffer assembled(spec.width, spec.height);
    for (int i = ctx->numTiles() - 1; i >= 0; --i) {
        const Tile t = ctx->tile(i);
        Framebuffer part(t.x1 - t.x0, t.y1 - t.y0, t.x0, t.y0);
        r.render(t, part);
        assembled.copyFrom(part);
    }
    EXPECT_TRUE(assembled.identical(ref));
    // And the Access Many path gives the same image.
    testing::BatchedAccess<PointerAccess<float>> batched(vol->access());
    TileRenderer<testing::BatchedAccess<PointerAccess<float>>> rb(*ctx, batched);
    Framebuffer fbb(spec.width, spec.height);
    for (int i = 0; i < ctx->numTiles(); ++i) rb.render(ctx->tile(i), fbb);
    EXPECT_TRUE(fbb.identical(ref));
    EXPECT_GT(batched.batches, 0u);
}

TEST(Render, OnlyTheEffectsTheSceneCallsForCostAnything) {
    auto vol = blobs();
    FrameSpec spec = blobSpec();
    RenderCounters base;
    Framebuffer baseFb;
    for (Effects e : {effect::kNone, effect::kPhong, effect::kDepthCue, effect::kShadows,
                      effect::kPhong | effect::kShadows | effect::kDepthCue}) {
        spec.effects = e;
        auto ctx = FrameContext::create(spec, vol->view());
        ASSERT_TRUE(ctx.ok()) << ctx.message();
        auto acc = vol->access();
        TileRenderer<PointerAccess<float>> r(*ctx, acc);
        EXPECT_EQ(r.effects(), e);
        Framebuffer fb(spec.width, spec.height);
        for (int i = 0; i < ctx->numTiles(); ++i) r.render(ctx->tile(i), fb);
        const RenderCounters& c = r.counters();
        EXPECT_EQ(c.primaryRays, uint64_t(spec.width * spec.height));
        if (e & effect::kShadows) {
            EXPECT_GT(c.shadowRays, c.hits / 2) << effectsName(e);
            EXPECT_GT(c.cellsVisited, base.cellsVisited);
        } else {
            EXPECT_EQ(c.shadowRays, 0u) << effectsName(e);
        }
        if (e == effect::kNone) {
            base = c;
            baseFb = fb;
            continue;
        }
        if (!(e & effect::kShadows)) {
            // Shading effects change colours, never the work of the traversal.
            EXPECT_EQ(c.cellsVisited, base.cellsVisited) << effectsName(e);
            EXPECT_EQ(c.voxelReads, base.voxelReads) << effectsName(e);
        }
        // Same hits and depths whatever the effects; colours differ.
        int differ = 0;
        for (size_t i = 0; i < fb.pixels().size(); ++i) {
            ASSERT_EQ(fb.pixels()[i].surface, baseFb.pixels()[i].surface);
            ASSERT_EQ(fb.pixels()[i].depth, baseFb.pixels()[i].depth);
            differ += std::memcmp(fb.pixels()[i].rgb, baseFb.pixels()[i].rgb, 12) != 0;
        }
        EXPECT_GT(differ, 100) << effectsName(e);
    }
}

TEST(Render, DepthCueFadesWithDistanceAndShadowsDarken) {
    auto vol = blobs();
    FrameSpec spec = blobSpec();
    spec.lights = {Light{LightType::kDirectional, Vec3(0, 0, -1), Vec3(0.0), Vec3(1.0), 1.0}};
    spec.surfaces = {Surface{0.0, Vec3(1.0)}};
    auto render = [&](Effects e) {
        spec.effects = e;
        auto ctx = FrameContext::create(spec, vol->view());
        auto acc = vol->access();
        TileRenderer<PointerAccess<float>> r(*ctx, acc);
        Framebuffer fb(spec.width, spec.height);
        for (int i = 0; i < ctx->numTiles(); ++i) r.render(ctx->tile(i), fb);
        return fb;
    };
    Framebuffer plain = render(effect::kNone), shadowed = render(effect::kShadows);
    // The slab under the balls (top face z = 9, seen from above) is darker where a ball is above.
    int darker = 0, brighter = 0;
    for (size_t i = 0; i < plain.pixels().size(); ++i) {
        const Pixel& a = plain.pixels()[i];
        const Pixel& b = shadowed.pixels()[i];
        if (!a.hit()) continue;
        if (b.rgb[0] < a.rgb[0] - 0.05f) ++darker;
        if (b.rgb[0] > a.rgb[0] + 1e-6f) ++brighter;
    }
    EXPECT_GT(darker, 50);
    EXPECT_EQ(brighter, 0);
    spec.depthCue.strength = 1.0;
    spec.depthCue.useBackground = false;
    spec.depthCue.color = Vec3(0.0);
    Framebuffer cued = render(effect::kDepthCue);
    // Brightness ratio falls with depth.
    double nearSum = 0, farSum = 0;
    int nearN = 0, farN = 0;
    std::vector<double> depths;
    for (const Pixel& p : plain.pixels())
        if (p.hit()) depths.push_back(p.depth);
    std::sort(depths.begin(), depths.end());
    const double d1 = depths[depths.size() / 4], d3 = depths[3 * depths.size() / 4];
    for (size_t i = 0; i < plain.pixels().size(); ++i) {
        const Pixel& a = plain.pixels()[i];
        if (!a.hit() || a.rgb[0] < 0.05f) continue;
        const double ratio = cued.pixels()[i].rgb[0] / a.rgb[0];
        if (a.depth < d1) {
            nearSum += ratio;
            ++nearN;
        } else if (a.depth > d3) {
            farSum += ratio;
            ++farN;
        }
    }
    ASSERT_GT(nearN, 10);
    ASSERT_GT(farN, 10);
    EXPECT_GT(nearSum / nearN, farSum / farN + 0.05);
}

TEST(Render, MipIsTheExactMaximumAlongEachRay) {
    std::mt19937_64 rng(21);
    std::uniform_real_distribution<float> u(0, 1);
    std::vector<float> noise(20 * 18 * 22);
    for (float& v : noise) v = u(rng) < 0.05f ? 100 * u(rng) : 5 * u(rng);
    auto vol = MemVolume::make({20, 18, 22}, [&](uint64_t x, uint64_t y, uint64_t z) {
        return noise[(x * 18 + y) * 22 + z];
    }, volume::MacrocellParams{4, 2});
    FrameSpec spec;
    spec.mode = Mode::kMip;
    spec.width = 40;
    spec.height = 36;
    spec.camera.projection = Projection::kOrthographic;
    spec.camera.eye = {10, 9, -30};
    spec.camera.target = {10, 9, 10};
    spec.camera.up = {0, 1, 0};
    spec.camera.height = 20;
    spec.mip.lo = 0;
    spec.mip.hi = 100;
    for (bool macro : {true, false}) {
        spec.useMacrocells = macro;
        auto ctx = FrameContext::create(spec, vol->view());
        ASSERT_TRUE(ctx.ok()) << ctx.message();
        auto acc = vol->access();
        TileRenderer<PointerAccess<float>> r(*ctx, acc);
        EXPECT_EQ(r.effects(), effect::kMip);
        int checked = 0;
        for (int y = 0; y < spec.height; y += 3)
            for (int x = 0; x < spec.width; x += 3) {
                const Pixel p = r.renderPixel(x, y);
                const Ray ray = ctx->primaryRay(x, y);
                // Oracle: dense sampling of the interpolant along the ray inside the box.
                const double hi[3] = {19, 17, 21};
                double t0 = 0, t1 = 1e300;
                for (int a = 0; a < 3; ++a) {
                    if (ray.dir[a] == 0) continue;
                    double ta = -ray.origin[a] / ray.dir[a], tb = (hi[a] - ray.origin[a]) / ray.dir[a];
                    if (ta > tb) std::swap(ta, tb);
                    t0 = std::max(t0, ta);
                    t1 = std::min(t1, tb);
                }
                bool inBox = t0 <= t1;
                for (int a = 0; a < 3; ++a)
                    if (ray.dir[a] == 0) inBox &= ray.origin[a] >= 0 && ray.origin[a] <= hi[a];
                ASSERT_EQ(p.hit(), inBox) << x << "," << y;
                if (!inBox) continue;
                double best = -1e30;
                for (int i = 0; i <= 4000; ++i) {
                    const double t = t0 + (t1 - t0) * i / 4000;
                    double q[3];
                    uint64_t c[3];
                    for (int a = 0; a < 3; ++a) {
                        q[a] = std::clamp(ray.origin[a] + ray.dir[a] * t, 0.0, hi[a]);
                        c[a] = std::min<uint64_t>(uint64_t(q[a]), uint64_t(hi[a]) - 1);
                        q[a] -= double(c[a]);
                    }
                    testing::LD cs[8];
                    for (int k = 0; k < 8; ++k)
                        cs[k] = vol->data[vol->layout.index(c[0] + (k >> 2 & 1), c[1] + (k >> 1 & 1),
                                                            c[2] + (k & 1))];
                    best = std::max(best, double(testing::trilinearLD(cs, q[0], q[1], q[2])));
                }
                EXPECT_GE(p.value, float(best) - 1e-4f);
                EXPECT_LE(p.value, float(best) + 0.2f);  // sampling misses O(h²) of a peak
                EXPECT_NEAR(p.rgb[0], std::clamp(p.value / 100.0f, 0.0f, 1.0f), 1e-6f);
                ++checked;
            }
        EXPECT_GT(checked, 100);
        if (macro) {
            EXPECT_GT(r.counters().macrocellsSkipped, 0u);
        }
    }
}

TEST(Render, DiagnosticViews) {
    auto vol = blobs();
    FrameSpec spec = blobSpec();
    spec.view = View::kTiles;
    spec.surfaces = {Surface{0.0, Vec3(1.0)}};
    spec.lights = {};
    spec.ambient = 1.0;  // flat shading: colour = base × tile brightness
    spec.diffuse = 0;
    auto ctx = FrameContext::create(spec, vol->view());
    ASSERT_TRUE(ctx.ok());
    auto acc = vol->access();
    TileRenderer<PointerAccess<float>> r(*ctx, acc);
    Framebuffer fb(spec.width, spec.height);
    for (int i = 0; i < ctx->numTiles(); ++i) r.render(ctx->tile(i), fb);
    // Inside a tile every hit pixel has the same brightness; neighbouring tiles mostly differ.
    std::set<float> levels;
    for (int i = 0; i < ctx->numTiles(); ++i) {
        const Tile t = ctx->tile(i);
        float level = -1;
        for (int y = t.y0; y < t.y1; ++y)
            for (int x = t.x0; x < t.x1; ++x) {
                const Pixel& p = fb.at(x, y);
                if (!p.hit()) continue;
                if (level < 0) level = p.rgb[0];
                ASSERT_EQ(p.rgb[0], level);
            }
        if (level >= 0) levels.insert(level);
    }
    EXPECT_GT(levels.size(), 5u);
    // Bricks view: hues change across level-3 bricks (32³ here: x < 32 and x ≥ 32 differ).
    spec.view = View::kBricks;
    auto ctx2 = FrameContext::create(spec, vol->view());
    TileRenderer<PointerAccess<float>> r2(*ctx2, acc);
    Framebuffer fb2(spec.width, spec.height);
    for (int i = 0; i < ctx2->numTiles(); ++i) r2.render(ctx2->tile(i), fb2);
    std::set<std::array<float, 3>> hues;
    for (const Pixel& p : fb2.pixels())
        if (p.hit()) hues.insert({p.rgb[0], p.rgb[1], p.rgb[2]});
    EXPECT_GE(hues.size(), 2u);
    // Normal view: colour = 0.5 + 0.5 n.
    spec.view = View::kNormal;
    auto ctx3 = FrameContext::create(spec, vol->view());
    TileRenderer<PointerAccess<float>> r3(*ctx3, acc);
    const Pixel p = r3.renderPixel(48, 40);
    ASSERT_TRUE(p.hit());
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(p.rgb[i], 0.5f + 0.5f * p.normal[i], 1e-6f);
}

TEST(Render, NoNanOrInfAnywhere) {
    // Random volumes (including constant ones and ones at the isovalue), random cameras inside,
    // outside and far away, every method.
    std::mt19937_64 rng(22);
    std::uniform_real_distribution<double> u(0, 1);
    for (int k = 0; k < 12; ++k) {
        const volume::Dims3 dims{2 + rng() % 12, 2 + rng() % 12, 2 + rng() % 12};
        const int kind = k % 3;
        auto vol = MemVolume::make(dims, [&](uint64_t, uint64_t, uint64_t) {
            return kind == 0 ? float(rng() % 4) : kind == 1 ? 2.0f : float(u(rng));
        }, volume::MacrocellParams{uint32_t(1 + rng() % 4), 2});
        FrameSpec spec;
        spec.width = 24;
        spec.height = 20;
        spec.tileSize = 7;
        spec.surfaces = {Surface{2.0, Vec3(1.0)}, Surface{0.5, Vec3(0.5)}};
        spec.effects = effect::kAllSurface;
        const Vec3 c(dims[0] / 2.0, dims[1] / 2.0, dims[2] / 2.0);
        const double dist = k % 4 == 0 ? 1e6 : k % 4 == 1 ? 0.1 : 3.0 * double(dims[0] + dims[1]);
        spec.camera.eye = c + Vec3(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5) * dist;
        spec.camera.target = c;
        spec.camera.up = {0.1, 0.2, 1};
        spec.camera.fovDeg = k % 4 == 0 ? 0.01 : 60;
        const Method methods[] = {Method::exact(), Method::exactFloat(), Method::linear(),
                                  Method::neubauer(2), Method::sampled(0.7), Method::reference()};
        spec.method = methods[k % 6];
        spec.view = k % 2 ? View::kTilesBricks : View::kShaded;
        auto ctx = FrameContext::create(spec, vol->view());
        ASSERT_TRUE(ctx.ok()) << ctx.message();
        Framebuffer fb(spec.width, spec.height);
        auto st = renderWith(*ctx, *vol, 2, fb);
        ASSERT_TRUE(st.ok());
        EXPECT_TRUE(fb.allFinite()) << "case " << k;
        spec.mode = Mode::kMip;
        spec.effects = 0;
        auto ctxm = FrameContext::create(spec, vol->view());
        ASSERT_TRUE(ctxm.ok()) << ctxm.message();
        auto stm = renderWith(*ctxm, *vol, 2, fb);
        ASSERT_TRUE(stm.ok());
        EXPECT_TRUE(fb.allFinite()) << "mip case " << k;
    }
}

TEST(Render, FrameContextRejectsBadSpecsNamingTheField) {
    auto vol = blobs();
    auto expectError = [&](FrameSpec s, const std::string& field) {
        auto c = FrameContext::create(s, vol->view());
        ASSERT_FALSE(c.ok()) << field;
        EXPECT_EQ(c.message().rfind(field, 0), 0u) << c.message();
    };
    FrameSpec s = blobSpec();
    s.camera.target = s.camera.eye;
    expectError(s, "camera.target");
    s = blobSpec();
    s.camera.up = s.camera.target - s.camera.eye;
    expectError(s, "camera.up");
    s = blobSpec();
    s.camera.fovDeg = 180;
    expectError(s, "camera.fov");
    s = blobSpec();
    s.surfaces.clear();
    expectError(s, "surfaces");
    s = blobSpec();
    s.surfaces[1].isovalue = std::nan("");
    expectError(s, "surfaces[1].isovalue");
    s = blobSpec();
    s.mode = Mode::kMip;
    s.effects = effect::kShadows;
    expectError(s, "effects");
    s = blobSpec();
    s.lights[0].direction = Vec3(0.0);
    expectError(s, "lights[0].direction");
    s = blobSpec();
    s.method = Method::sampled(0);
    expectError(s, "method");
    s = blobSpec();
    s.width = 0;
    expectError(s, "image.width: 0 must be in 1..65536");
    s = blobSpec();
    s.height = 70000;
    expectError(s, "image.height: 70000");
}

TEST(ImageIo, PngAndExrWithDepthAndNormals) {
    auto vol = blobs();
    FrameSpec spec = blobSpec();
    auto ctx = FrameContext::create(spec, vol->view());
    ASSERT_TRUE(ctx.ok());
    Framebuffer fb(spec.width, spec.height);
    ASSERT_TRUE(renderWith(*ctx, *vol, 2, fb).ok());
    const testutil::TempDir tmp;  // removed, with the images, when the test ends
    const fs::path& dir = tmp.path();
    const std::string png = (dir / "a.png").string(), exr = (dir / "a.exr").string();
    ASSERT_TRUE(writeImage(fb, png).ok());
    ASSERT_TRUE(writeImage(fb, exr, {.aux = true}).ok());
    auto a = readImage(png);
    ASSERT_TRUE(a.ok()) << a.message();
    EXPECT_EQ(a->width, spec.width);
    EXPECT_EQ(a->height, spec.height);
    EXPECT_EQ(a->channels, 3);
    auto b = readImage(exr);
    ASSERT_TRUE(b.ok()) << b.message();
    ASSERT_EQ(b->channels, 8);
    auto ch = [&](const std::string& n) {
        for (int i = 0; i < b->channels; ++i)
            if (b->channelNames[size_t(i)] == n) return i;
        return -1;
    };
    const int z = ch("Z"), nx = ch("N.X"), nz = ch("N.Z"), mask = ch("mask"), r = ch("R");
    ASSERT_GE(z, 0);
    ASSERT_GE(nx, 0);
    ASSERT_GE(nz, 0);
    ASSERT_GE(mask, 0);
    ASSERT_GE(r, 0);
    int hits = 0;
    for (int y = 0; y < spec.height; ++y)
        for (int x = 0; x < spec.width; ++x) {
            const Pixel& p = fb.at(x, y);
            EXPECT_EQ(b->at(x, y, mask), p.hit() ? 1.0f : 0.0f);
            EXPECT_EQ(b->at(x, y, z), p.hit() ? float(p.depth) : 0.0f);
            EXPECT_EQ(b->at(x, y, nz), p.normal[2]);
            EXPECT_EQ(b->at(x, y, r), p.rgb[0]);
            EXPECT_NEAR(a->at(x, y, 0), std::round(std::clamp(p.rgb[0], 0.0f, 1.0f) * 255) / 255, 1e-6);
            hits += p.hit();
        }
    EXPECT_GT(hits, 1000);
    auto bad = writeImage(fb, (dir / "no/such/dir/x.png").string());
    EXPECT_FALSE(bad.ok());
    EXPECT_NE(bad.message().find("x.png"), std::string::npos) << bad.message();
}

TEST(ThreadPool, NamedThreadsStartStopAndErrors) {
    RenderThreadPool pool("tp");
    EXPECT_FALSE(pool.runOnAll([](unsigned) {}).ok());  // not running
    ASSERT_TRUE(pool.start(3).ok());
    EXPECT_FALSE(pool.start(2).ok());  // already running
    std::vector<std::string> names(3);
    std::atomic<int> calls{0};
    ASSERT_TRUE(pool.runOnAll([&](unsigned i) {
        char buf[16] = {};
        pthread_getname_np(pthread_self(), buf, sizeof buf);
        names[i] = buf;
        ++calls;
    }).ok());
    EXPECT_EQ(calls.load(), 3);
    EXPECT_EQ(names[0], "tp-0");
    EXPECT_EQ(names[2], "tp-2");
    auto st = pool.runOnAll([](unsigned i) {
        if (i == 1) throw std::runtime_error("boom");
    });
    ASSERT_FALSE(st.ok());
    EXPECT_NE(st.message().find("boom"), std::string::npos);
    ASSERT_TRUE(pool.runOnAll([&](unsigned) { ++calls; }).ok());  // still usable
    EXPECT_EQ(calls.load(), 6);
    pool.stop();
    pool.stop();
    EXPECT_FALSE(pool.running());
    ASSERT_TRUE(pool.start(1).ok());
    ASSERT_TRUE(pool.runOnAll([&](unsigned) { ++calls; }).ok());
    EXPECT_EQ(calls.load(), 7);
    EXPECT_FALSE(RenderThreadPool("x").start(0).ok());
}

}  // namespace
}  // namespace vmdsm::render
