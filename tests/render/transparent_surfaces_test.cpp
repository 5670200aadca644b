// Transparent isosurfaces (FrameSpec::surfaces[i].opacity < 1, the kTransparent kernel): every
// crossing of every surface composited front to back in ray order. Against closed forms: nested
// spheres of a distance field (4 crossings through the centre), two isovalues interleaved inside
// one cell (checked against a brute-force long-double scan), a tangent ray (a double root),
// shadows through a transparent sheet, early termination. Opaque surfaces in the transparent
// kernel give the first-hit kernel's pixels bitwise; the image is the same for any thread count,
// for batched access and for packets; bad opacities are named.
//
// "Flat" shading (ambient 1, diffuse 0, no Phong) makes a crossing's colour exactly its surface's
// colour, so the composite is known in closed form; pixels are float, hence the 1e-6 tolerance.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "render/scene.h"
#include "render/thread_pool.h"
#include "render/tile_renderer.h"
#include "test_volumes.h"

namespace vmdsm::render {
namespace {

using testing::MemVolume;
using PA = volume::PointerAccess<float>;

constexpr double kPixelTol = 1e-6;  // the composite in double, stored as float

// One pixel whose ray is `from` → `to` (an orthographic 1×1 image: the ray is the eye's).
FrameSpec rayScene(Vec3 from, Vec3 to) {
    FrameSpec s;
    s.width = s.height = 1;
    s.camera.projection = Projection::kOrthographic;
    s.camera.eye = from;
    s.camera.target = to;
    s.camera.up = std::abs(to.z - from.z) > 1e-9 ? Vec3(1, 0, 0) : Vec3(0, 0, 1);
    s.camera.height = 1;
    s.ambient = 1;  // flat: a crossing's colour is its surface's
    s.diffuse = 0;
    s.background = {0.1, 0.2, 0.3};
    return s;
}

template <class Access>
Pixel renderOne(const FrameSpec& s, const VolumeView& view, Access acc, RenderCounters* k = nullptr) {
    auto ctx = FrameContext::create(s, view);
    EXPECT_TRUE(ctx.ok()) << ctx.message();
    if (!ctx.ok()) return {};
    TileRenderer<Access> r(*ctx, acc);
    const Pixel p = r.renderPixel(0, 0);
    if (k) *k = r.counters();
    return p;
}

// Front-to-back composite of `layers` (colour, opacity) over `bg`.
Vec3 composite(const std::vector<std::pair<Vec3, double>>& layers, Vec3 bg) {
    Vec3 c(0.0);
    double T = 1;
    for (const auto& [col, a] : layers) {
        c += col * (T * a);
        T *= 1 - a;
    }
    return c + bg * T;
}

void expectColor(const Pixel& p, Vec3 want, const char* what) {
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(p.rgb[i], want[i], kPixelTol) << what << " channel " << i;
}

// f = distance from (20, 20, 20): isovalues 5 and 10 are nested spheres.
std::unique_ptr<MemVolume> distanceField() {
    return MemVolume::make({41, 41, 41}, [](uint64_t x, uint64_t y, uint64_t z) {
        return float(std::sqrt(std::pow(x - 20.0, 2) + std::pow(y - 20.0, 2) + std::pow(z - 20.0, 2)));
    });
}

TEST(TransparentSurfaces, NestedSpheresGiveTheAnalyticComposite) {
    auto vol = distanceField();
    const Vec3 inner(0.9, 0.2, 0.1), outer(0.1, 0.5, 0.9);
    const double aIn = 0.55, aOut = 0.3;
    FrameSpec s = rayScene({-5, 20, 20}, {20, 20, 20});
    s.surfaces = {Surface{5, inner, aIn}, Surface{10, outer, aOut}};
    s.surfaceEarlyTermination = 1;
    auto ctx = FrameContext::create(s, vol->view());
    ASSERT_TRUE(ctx.ok()) << ctx.message();
    EXPECT_EQ(effectsName(ctx->effects()), "lambertian+transparent");

    // Along the grid line y = z = 20 the field is |x - 20| exactly: crossings at x = 10, 15, 25,
    // 30, in that order, of surfaces 1, 0, 0, 1.
    {
        auto acc = vol->access();
        TileRenderer<PA> r(*ctx, acc);
        std::vector<Crossing> xs;
        r.traverser().crossings(ctx->primaryRay(0, 0), 0, std::numeric_limits<double>::infinity(),
                                [&](const Crossing& c) {
                                    xs.push_back(c);
                                    return true;
                                });
        ASSERT_EQ(xs.size(), 4u);
        const double wantT[4] = {15, 20, 30, 35};  // the eye is at x = -5
        const int wantS[4] = {1, 0, 0, 1};
        for (int i = 0; i < 4; ++i) {
            EXPECT_NEAR(xs[size_t(i)].t, wantT[i], 1e-9) << i;
            EXPECT_EQ(xs[size_t(i)].surface, wantS[i]) << i;
        }
    }
    RenderCounters k;
    const Pixel p = renderOne(s, vol->view(), vol->access(), &k);
    expectColor(p, composite({{outer, aOut}, {inner, aIn}, {inner, aIn}, {outer, aOut}}, s.background),
                "axis ray");
    EXPECT_EQ(k.surfaceCrossings, 4u);
    EXPECT_EQ(k.hits, 1u);
    EXPECT_EQ(p.surface, 1);  // the first crossing's
    EXPECT_NEAR(p.depth, 15, 1e-9);
    EXPECT_FLOAT_EQ(p.value, 10.0f);

    // A diagonal ray through the centre also crosses each sphere twice; one that passes 7 voxels
    // from the centre crosses only the outer sphere.
    FrameSpec diag = s;
    diag.camera.eye = {-1, -1, -1};
    diag.camera.up = {0, 0, 1};
    expectColor(renderOne(diag, vol->view(), vol->access(), &k),
                composite({{outer, aOut}, {inner, aIn}, {inner, aIn}, {outer, aOut}}, s.background),
                "diagonal ray");
    EXPECT_EQ(k.surfaceCrossings, 4u);
    FrameSpec off = s;
    off.camera.eye = {-5, 27, 20};
    off.camera.target = {20, 27, 20};
    expectColor(renderOne(off, vol->view(), vol->access(), &k),
                composite({{outer, aOut}, {outer, aOut}}, s.background), "off-centre ray");
    EXPECT_EQ(k.surfaceCrossings, 2u);
}

TEST(TransparentSurfaces, EarlyTerminationStopsAtTheStatedOpacity) {
    auto vol = distanceField();
    const Vec3 inner(0.9, 0.2, 0.1), outer(0.1, 0.5, 0.9);
    FrameSpec s = rayScene({-5, 20, 20}, {20, 20, 20});
    s.surfaces = {Surface{5, inner, 0.5}, Surface{10, outer, 0.6}};
    s.surfaceEarlyTermination = 0.5;  // the outer sphere's 0.6 is enough
    RenderCounters k;
    expectColor(renderOne(s, vol->view(), vol->access(), &k), composite({{outer, 0.6}}, s.background),
                "terminated");
    EXPECT_EQ(k.surfaceCrossings, 1u);
    s.surfaceEarlyTermination = 0.75;  // 0.6, then 0.8 ≥ 0.75 at the inner sphere
    expectColor(renderOne(s, vol->view(), vol->access(), &k),
                composite({{outer, 0.6}, {inner, 0.5}}, s.background), "terminated later");
    EXPECT_EQ(k.surfaceCrossings, 2u);
    // An opaque surface ends the ray whatever the threshold; an invisible one is counted, not
    // shaded.
    s.surfaceEarlyTermination = 1;
    s.surfaces = {Surface{5, inner, 1.0}, Surface{10, outer, 0.0}};
    const Pixel p = renderOne(s, vol->view(), vol->access(), &k);
    expectColor(p, inner, "opaque inside an invisible sphere");
    EXPECT_EQ(k.surfaceCrossings, 2u);  // the outer (invisible) and the inner
    EXPECT_EQ(p.surface, 0);            // the first visible crossing
}

// The cell of a 2×2×2 volume whose corners of popcount k are b[k]: along the diagonal
// p(s) = (s, s, s) the trilinear field is the cubic with Bernstein coefficients b.
std::unique_ptr<MemVolume> bernsteinCell(const float b[4]) {
    return MemVolume::make({2, 2, 2}, [b](uint64_t x, uint64_t y, uint64_t z) {
        return b[x + y + z];
    });
}

long double trilinearLD(const float c[8], long double u, long double v, long double w) {
    long double f = 0;
    for (int i = 0; i < 8; ++i)
        f += (long double)c[i] * ((i >> 2 & 1) ? u : 1 - u) * ((i >> 1 & 1) ? v : 1 - v) *
             ((i & 1) ? w : 1 - w);
    return f;
}

TEST(TransparentSurfaces, CrossingsOfTwoIsovaluesInOneCellComeInRayOrder) {
    // Bernstein (0, 2, -1, 1): f rises to ~0.7, falls to ~0.27, rises to 1. Isovalues 0.6
    // (surface 0) and 0.4 (surface 1) interleave: 1, 0, 0, 1, 1, 0.
    const float b[4] = {0, 2, -1, 1};
    auto vol = bernsteinCell(b);
    float corners[8];
    for (int i = 0; i < 8; ++i) corners[i] = b[(i >> 2 & 1) + (i >> 1 & 1) + (i & 1)];
    const Vec3 c0(0.9, 0.1, 0.1), c1(0.1, 0.9, 0.2);
    // Slightly off the diagonal, entering through the face z = 0.
    const Vec3 d = Vec3(1, 1, 1.02) / std::sqrt(1 + 1 + 1.02 * 1.02);
    const Vec3 o = Vec3(0.013, 0.021, 0) - d * 2.0;
    FrameSpec s = rayScene(o, o + d * 10.0);
    s.surfaces = {Surface{0.6, c0, 0.35}, Surface{0.4, c1, 0.25}};
    s.surfaceEarlyTermination = 1;
    auto ctx = FrameContext::create(s, vol->view());
    ASSERT_TRUE(ctx.ok()) << ctx.message();
    const Ray ray = ctx->primaryRay(0, 0);

    // The oracle: a dense scan of f along the ray in long double, each change of side bisected.
    struct Want {
        long double t;
        int surface;
    };
    std::vector<Want> want;
    long double tIn = 0, tOut = std::numeric_limits<long double>::infinity();
    for (int a = 0; a < 3; ++a) {
        tIn = std::max(tIn, (0 - (long double)ray.origin[a]) / ray.dir[a]);
        tOut = std::min(tOut, (1 - (long double)ray.origin[a]) / ray.dir[a]);
    }
    auto f = [&](long double t) {
        return trilinearLD(corners, ray.origin.x + t * ray.dir.x, ray.origin.y + t * ray.dir.y,
                           ray.origin.z + t * ray.dir.z);
    };
    const int n = 200000;
    for (int si = 0; si < 2; ++si) {
        const long double iso = s.surfaces[size_t(si)].isovalue;
        for (int i = 0; i < n; ++i) {
            long double a = tIn + (tOut - tIn) * i / n, bb = tIn + (tOut - tIn) * (i + 1) / n;
            const bool ia = f(a) >= iso;
            if ((f(bb) >= iso) == ia) continue;
            for (int it = 0; it < 80; ++it) {
                const long double m = (a + bb) / 2;
                ((f(m) >= iso) == ia ? a : bb) = m;
            }
            want.push_back({bb, si});
        }
    }
    std::sort(want.begin(), want.end(), [](const Want& x, const Want& y) { return x.t < y.t; });
    ASSERT_EQ(want.size(), 6u);

    auto acc = vol->access();
    TileRenderer<PA> r(*ctx, acc);
    std::vector<Crossing> got;
    r.traverser().crossings(ray, 0, std::numeric_limits<double>::infinity(), [&](const Crossing& c) {
        got.push_back(c);
        return true;
    });
    ASSERT_EQ(got.size(), want.size());
    const int order[6] = {1, 0, 0, 1, 1, 0};
    std::vector<std::pair<Vec3, double>> layers;
    for (size_t i = 0; i < got.size(); ++i) {
        EXPECT_EQ(got[i].surface, want[i].surface) << i;
        EXPECT_EQ(got[i].surface, order[i]) << i;
        EXPECT_NEAR(got[i].t, double(want[i].t), 1e-9) << i;
        if (i > 0) {
            EXPECT_LT(got[i - 1].t, got[i].t) << i;
        }
        const Surface& sf = s.surfaces[size_t(got[i].surface)];
        layers.push_back({sf.color, sf.opacity});
    }
    expectColor(renderOne(s, vol->view(), vol->access()), composite(layers, s.background),
                "interleaved");
}

TEST(TransparentSurfaces, ATangentRayEntersAndLeavesAtItsDoubleRoot) {
    // Bernstein (-3, 1, 1, -3) along the diagonal: f = -3·(1 - 2s)², touching 0 from below at
    // s = ½. By the tie rule (f = iso is inside) the ray enters there and leaves just after:
    // two crossings at one point, composited twice (the limit of rays passing just inside).
    // The ray's direction is (1, 1, 1), not normalised, so that the cubic along it is exact and
    // the double root is exactly one (a unit diagonal would round it to a pair or to none).
    const float b[4] = {-3, 1, 1, -3};
    auto vol = bernsteinCell(b);
    const Vec3 col(0.8, 0.6, 0.2);
    FrameSpec s = rayScene({-1, -1, -1}, {2, 2, 2});
    s.surfaces = {Surface{0, col, 0.4}};
    s.surfaceEarlyTermination = 1;
    const Ray ray{Vec3(-1, -1, -1), Vec3(1, 1, 1)};
    auto tangent = [&](const MemVolume& v, std::vector<Crossing>& xs, RenderCounters& k) {
        auto ctx = FrameContext::create(s, v.view());
        EXPECT_TRUE(ctx.ok()) << ctx.message();
        auto acc = v.access();
        TileRenderer<PA> r(*ctx, acc);
        EXPECT_EQ(r.effects(), effect::kTransparent);
        xs.clear();
        r.traverser().crossings(ray, 0, std::numeric_limits<double>::infinity(),
                                [&](const Crossing& c) {
                                    xs.push_back(c);
                                    return true;
                                });
        r.resetCounters();
        const Pixel p = TileKernel<PA, effect::kTransparent>::pixelRay(r, ray, ctx->tile(0));
        k = r.counters();
        return p;
    };
    std::vector<Crossing> xs;
    RenderCounters k;
    const Pixel p = tangent(*vol, xs, k);
    ASSERT_EQ(xs.size(), 2u);
    EXPECT_TRUE(xs[0].entering);
    EXPECT_FALSE(xs[1].entering);
    // s = ½ of the cell (one unit of t per voxel along each axis). Near a double root f departs
    // from the isovalue only quadratically, below the rounding of the cubic's evaluation within
    // about √ε of it: both crossings are known to that.
    EXPECT_NEAR(xs[0].t, 1.5, 1e-8);
    EXPECT_NEAR(xs[1].t, 1.5, 1e-8);
    EXPECT_LT(xs[0].t, xs[1].t);
    expectColor(p, composite({{col, 0.4}, {col, 0.4}}, s.background), "tangent from below");
    EXPECT_EQ(k.surfaceCrossings, 2u);
    // Touching from above (f = 3·(1 - 2s)² ≥ 0, inside all along) is no crossing at all.
    const float up[4] = {3, -1, -1, 3};
    auto vol2 = bernsteinCell(up);
    const Pixel q = tangent(*vol2, xs, k);
    EXPECT_TRUE(xs.empty());
    expectColor(q, s.background, "tangent from above");
    EXPECT_FALSE(q.hit());
    EXPECT_EQ(k.surfaceCrossings, 0u);
}

TEST(TransparentSurfaces, ShadowsPassThroughByTheTransmittance) {
    // f = x: a transparent sheet at x = 10 before an opaque wall at x = 30, lit by the headlight.
    // The wall's light passes the sheet: 0.5·sheet + 0.5·(0.5·wall).
    auto vol = MemVolume::make({41, 9, 9}, [](uint64_t x, uint64_t, uint64_t) { return float(x); });
    const Vec3 sheet(0.2, 0.8, 0.4), wall(0.9, 0.7, 0.5);
    FrameSpec s = rayScene({-5, 4.3, 4.6}, {20, 4.3, 4.6});
    s.ambient = 0;
    s.diffuse = 1;  // the normals face the light: n·L = 1 exactly
    s.lights = {Light{LightType::kHeadlight}};  // (the default is a key light off the view)
    s.surfaces = {Surface{10, sheet, 0.5}, Surface{30, wall, 1.0}};
    RenderCounters k;
    expectColor(renderOne(s, vol->view(), vol->access(), &k),
                composite({{sheet, 0.5}, {wall, 1.0}}, s.background), "unshadowed");
    EXPECT_EQ(k.shadowRays, 0u);
    s.effects = effect::kShadows;
    expectColor(renderOne(s, vol->view(), vol->access(), &k),
                composite({{sheet, 0.5}, {wall * 0.5, 1.0}}, s.background), "shadowed");
    EXPECT_EQ(k.shadowRays, 2u);
    EXPECT_EQ(k.surfaceCrossings, 2u);  // primary rays only
    // An opaque sheet in the transparent kernel is a full shadow (the second surface keeps the
    // kernel transparent without being crossed: its isovalue lies beyond the data).
    s.surfaces = {Surface{10, sheet, 1.0}, Surface{1e6, wall, 0.5}};
    FrameSpec behind = s;
    behind.camera.eye = {35, 4.3, 4.6};  // looking back at the sheet from the far side
    behind.camera.target = {0, 4.3, 4.6};
    // From x = 35 the ray starts inside the sheet's side (f ≥ 10) and leaves it at x = 10: the
    // sheet faces away from the light there, lit two-sidedly, and nothing lies towards the
    // headlight (behind the viewer) but the box.
    expectColor(renderOne(behind, vol->view(), vol->access(), &k), sheet, "opaque, lit");
}

// A ball in noise (as the DVR tests use), several surfaces.
std::unique_ptr<MemVolume> ballInNoise() {
    std::mt19937_64 rng(9);
    std::uniform_real_distribution<float> u(0, 1);
    std::vector<float> noise(32 * 30 * 31);
    for (float& v : noise) v = 8 * u(rng);
    return MemVolume::make({32, 30, 31}, [&](uint64_t x, uint64_t y, uint64_t z) {
        const double r = std::sqrt(std::pow(x - 17.0, 2) + std::pow(y - 14.0, 2) + std::pow(z - 15.0, 2));
        return float(std::max(0.0, 100 - 9 * r)) + noise[(x * 30 + y) * 31 + z];
    });
}

FrameSpec ballScene() {
    FrameSpec s;
    s.width = 36;
    s.height = 30;
    s.tileSize = 8;
    s.camera.eye = {-30, 14, 40};
    s.camera.target = {16, 15, 15};
    s.camera.up = {0, 0, 1};
    s.lights = {Light{LightType::kDirectional, Vec3(0.3, 1, -0.6)},
                Light{LightType::kPoint, Vec3(0.0), Vec3(40, -20, 50), Vec3(1, 0.9, 0.8), 0.6}};
    return s;
}

template <class Access>
std::vector<Pixel> renderAll(const FrameSpec& s, const VolumeView& view, Access acc,
                             RenderCounters* counters = nullptr) {
    auto ctx = FrameContext::create(s, view);
    EXPECT_TRUE(ctx.ok()) << ctx.message();
    if (!ctx.ok()) return {};
    TileRenderer<Access> r(*ctx, acc);
    std::vector<Pixel> out;
    for (int y = 0; y < s.height; ++y)
        for (int x = 0; x < s.width; ++x) out.push_back(r.renderPixel(x, y));
    if (counters) *counters = r.counters();
    return out;
}

bool samePixels(const std::vector<Pixel>& a, const std::vector<Pixel>& b) {
    if (a.size() != b.size()) return false;
    for (size_t i = 0; i < a.size(); ++i) {
        const Pixel &p = a[i], &q = b[i];
        for (int c = 0; c < 3; ++c)
            if (std::memcmp(&p.rgb[c], &q.rgb[c], sizeof(float)) != 0 ||
                std::memcmp(&p.normal[c], &q.normal[c], sizeof(float)) != 0)
                return false;
        if (std::memcmp(&p.depth, &q.depth, sizeof p.depth) != 0 || p.surface != q.surface ||
            std::memcmp(&p.value, &q.value, sizeof p.value) != 0)
            return false;
    }
    return true;
}

TEST(TransparentSurfaces, OpaqueSurfacesInTheTransparentKernelAreTheFirstHitBitwise) {
    auto vol = ballInNoise();
    for (Effects e : {effect::kNone, effect::kPhong | effect::kShadows,
                      effect::kPhong | effect::kShadows | effect::kDepthCue}) {
        SCOPED_TRACE(effectsName(e));
        FrameSpec opaque = ballScene();
        opaque.effects = e;
        opaque.surfaces = {Surface{40, Vec3(0.9, 0.6, 0.3)}, Surface{70, Vec3(0.3, 0.6, 0.9)}};
        auto octx = FrameContext::create(opaque, vol->view());
        ASSERT_TRUE(octx.ok());
        EXPECT_EQ(octx->effects() & effect::kTransparent, 0u) << "opaque scenes keep the old kernel";
        RenderCounters ko, kt;
        const auto a = renderAll(opaque, vol->view(), vol->access(), &ko);
        EXPECT_EQ(ko.surfaceCrossings, 0u);
        // A third, transparent surface no ray meets (beyond the data) switches the kernel.
        FrameSpec t = opaque;
        t.surfaces.push_back(Surface{1e6, Vec3(1.0), 0.5});
        auto tctx = FrameContext::create(t, vol->view());
        ASSERT_TRUE(tctx.ok());
        EXPECT_NE(tctx->effects() & effect::kTransparent, 0u);
        const auto b = renderAll(t, vol->view(), vol->access(), &kt);
        EXPECT_GT(ko.hits, 100u);
        EXPECT_EQ(kt.hits, ko.hits);
        EXPECT_EQ(kt.surfaceCrossings, ko.hits);  // the opaque first crossing ends each ray
        EXPECT_EQ(kt.shadowRays, ko.shadowRays);
        EXPECT_TRUE(samePixels(a, b));
    }
}

TEST(TransparentSurfaces, SameImageForAnyThreadCountBatchedAccessAndPackets) {
    auto vol = ballInNoise();
    FrameSpec s = ballScene();
    s.effects = effect::kPhong | effect::kShadows;
    s.surfaces = {Surface{30, Vec3(0.9, 0.8, 0.7), 0.3}, Surface{60, Vec3(0.9, 0.3, 0.2), 0.5},
                  Surface{85, Vec3(0.2, 0.4, 0.9), 1.0}};
    auto ctx = FrameContext::create(s, vol->view());
    ASSERT_TRUE(ctx.ok()) << ctx.message();
    EXPECT_EQ(effectsName(ctx->effects()), "lambertian+phong+shadows+transparent");
    auto render = [&](unsigned threads) {
        RenderThreadPool pool("transparent");
        EXPECT_TRUE(pool.start(threads).ok());
        Framebuffer fb(s.width, s.height);
        auto st = renderFrame<PA>(pool, *ctx, [&](unsigned) { return vol->access(); }, fb);
        EXPECT_TRUE(st.ok()) << st.message();
        std::vector<Pixel> px;
        for (int y = 0; y < s.height; ++y)
            for (int x = 0; x < s.width; ++x) px.push_back(fb.at(x, y));
        return std::make_pair(px, st.ok() ? st->counters : RenderCounters{});
    };
    const auto [one, k1] = render(1);
    const auto [three, k3] = render(3);
    EXPECT_TRUE(samePixels(one, three));
    EXPECT_EQ(k1.surfaceCrossings, k3.surfaceCrossings);
    EXPECT_GT(k1.surfaceCrossings, k1.hits) << "rays composite more than one crossing";
    RenderCounters kb;
    const auto batched = renderAll(s, vol->view(),
                                   testing::BatchedAccess<PA>(vol->access()), &kb);
    EXPECT_TRUE(samePixels(one, batched));
    EXPECT_EQ(kb.surfaceCrossings, k1.surfaceCrossings);
    FrameSpec pk = s;
    pk.packets = true;
    auto pctx = FrameContext::create(pk, vol->view());
    ASSERT_TRUE(pctx.ok());
    Framebuffer fb(s.width, s.height);
    auto acc = vol->access();
    TileRenderer<PA> r(*pctx, acc);
    for (int i = 0; i < pctx->numTiles(); ++i) r.render(pctx->tile(i), fb);
    std::vector<Pixel> packets;
    for (int y = 0; y < s.height; ++y)
        for (int x = 0; x < s.width; ++x) packets.push_back(fb.at(x, y));
    EXPECT_TRUE(samePixels(one, packets));
    // Transparency changes the picture.
    FrameSpec o = s;
    for (Surface& sf : o.surfaces) sf.opacity = 1;
    EXPECT_FALSE(samePixels(one, renderAll(o, vol->view(), vol->access())));
}

TEST(TransparentSurfaces, BadOpacitiesAndTooManySurfacesAreNamed) {
    auto vol = ballInNoise();
    FrameSpec s = ballScene();
    s.surfaces = {Surface{30}, Surface{60, Vec3(1.0), std::nan("")}};
    auto c = FrameContext::create(s, vol->view());
    ASSERT_FALSE(c.ok());
    EXPECT_NE(c.message().find("surfaces[1].opacity: nan must be in [0, 1]"), std::string::npos)
        << c.message();
    s.surfaces[1].opacity = -0.25;
    c = FrameContext::create(s, vol->view());
    ASSERT_FALSE(c.ok());
    EXPECT_NE(c.message().find("surfaces[1].opacity: -0.25 must be in [0, 1]"), std::string::npos)
        << c.message();
    s.surfaces[1].opacity = 0.5;
    s.surfaceEarlyTermination = 0;
    c = FrameContext::create(s, vol->view());
    ASSERT_FALSE(c.ok());
    EXPECT_NE(c.message().find("surface_early_termination: 0 must be in (0, 1]"), std::string::npos)
        << c.message();

    struct Bad {
        const char* json;
        const char* want;
    };
    const Bad bad[] = {
        {R"({"surfaces": [{"isovalue": 1}, {"isovalue": 2, "opacity": 1.5}]})",
         "surfaces[1].opacity: 1.5 must be in [0, 1]"},
        {R"({"surfaces": [{"isovalue": 1, "opacity": -0.1}]})",
         "surfaces[0].opacity: -0.1 must be in [0, 1]"},
        {R"({"surfaces": [{"isovalue": 1, "opacity": "half"}]})",
         "surfaces[0].opacity: must be a number"},
        {R"({"surfaces": [{"isovalue": 1}, {"isovalue": 2}, {"isovalue": 3}, {"isovalue": 4},
                          {"isovalue": 5}, {"isovalue": 6}, {"isovalue": 7}, {"isovalue": 8},
                          {"isovalue": 9}]})",
         "surfaces: 9 surfaces, at most 8"},
        {R"({"isovalue": 1, "surface_early_termination": 1.5})",
         "surface_early_termination: 1.5 must be in (0, 1]"},
        {R"({"surfaces": [{"isovalue": 1, "alpha": 0.5}]})", "surfaces[0].alpha: unknown field"},
    };
    for (const Bad& b : bad) {
        auto sc = parseScene(std::string(b.json), "t.json");
        ASSERT_FALSE(sc.ok()) << b.json;
        EXPECT_NE(sc.message().find(std::string("t.json: ") + b.want), std::string::npos)
            << sc.message();
    }
    auto ok = parseScene(std::string(R"({"surfaces": [{"isovalue": 1, "opacity": 0.25},
        {"isovalue": 2}], "surface_early_termination": 0.9})"), "t.json");
    ASSERT_TRUE(ok.ok()) << ok.message();
    EXPECT_EQ(ok->frame.surfaces[0].opacity, 0.25);
    EXPECT_EQ(ok->frame.surfaces[1].opacity, 1.0);
    EXPECT_EQ(ok->frame.surfaceEarlyTermination, 0.9);
}

}  // namespace
}  // namespace vmdsm::render
