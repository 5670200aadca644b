// Direct volume rendering: the composite against closed forms and a brute-force reference, the
// empty-space table never hiding an opaque value, skipping and early termination changing the
// image by nothing (or by at most what they promise), the same image for any thread count and
// for batched access, and every malformed DVR field named.
#include "render/dvr.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <random>

#include <nlohmann/json.hpp>

#include "render/scene.h"
#include "render/thread_pool.h"
#include "render/tile_renderer.h"
#include "test_volumes.h"

namespace vmdsm::render {
namespace {

using testing::MemVolume;

std::shared_ptr<const TransferFunction> tfOf(std::vector<TfPoint> pts) {
    auto tf = TransferFunction::fromPoints(std::move(pts), "tf");
    EXPECT_TRUE(tf.ok()) << tf.message();
    return std::make_shared<const TransferFunction>(std::move(*tf));
}

struct NoShade {
    static constexpr bool kShade = false;
    Vec3 operator()(const double*, const double*, const CellStep&, const Vec3& c) const { return c; }
};

FrameSpec dvrSpec(std::shared_ptr<const TransferFunction> tf, double lo, double hi) {
    FrameSpec s;
    s.mode = Mode::kDvr;
    s.width = 36;
    s.height = 30;
    s.camera.eye = {-30, 14, 40};
    s.camera.target = {16, 15, 15};
    s.camera.up = {0, 0, 1};
    s.dvr.transfer = std::move(tf);
    s.dvr.lo = lo;
    s.dvr.hi = hi;
    s.background = {0.1, 0.2, 0.3};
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

TEST(Dvr, ConstantMediumMatchesTheClosedForm) {
    // f = 5 everywhere, opacity 0.2 per voxel, a constant colour: n samples of α = 1 − 0.8^step
    // give A = 1 − 0.8^(n·step) and C = colour · A.
    auto vol = MemVolume::make({33, 33, 33}, [](uint64_t, uint64_t, uint64_t) { return 5.0f; });
    const Vec3 col(0.6, 0.3, 0.1);
    FrameSpec s = dvrSpec(tfOf({{0, col, 0.2}, {1, col, 0.2}}), 0, 10);
    s.dvr.earlyTermination = 1;
    for (double step : {0.5, 0.25, 1.0, 0.3}) {
        s.dvr.step = step;
        VolumeView view = vol->view();
        auto ctx = FrameContext::create(s, view);
        ASSERT_TRUE(ctx.ok()) << ctx.message();
        auto acc = vol->access();
        TileRenderer<volume::PointerAccess<float>> r(*ctx, acc);
        NoShade shade;
        const Ray ray{Vec3(10.3, 12.7, -5), Vec3(0, 0, 1)};  // 32 voxels through the box
        auto a = r.traverser().composite(ray, shade);
        ASSERT_TRUE(a.has_value());
        const int n = int(std::ceil(32.0 / step - 0.5));  // samples at (k + ½)·step < 32
        EXPECT_EQ(a->samples, uint64_t(n)) << step;
        const double A = 1 - std::pow(0.8, n * step);
        EXPECT_NEAR(a->alpha, A, 1e-12) << step;
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(a->color[c], col[c] * A, 1e-12) << step;
        EXPECT_NEAR(a->tFirst, 5 + 0.5 * step, 1e-12);  // world t of the first sample
    }
}

TEST(Dvr, PreintegrationMatchesTheClosedFormAndCatchesASpikeThatSamplingStepsOver) {
    // A constant medium: the segments cover the whole 32 voxels, whatever the step.
    auto flat = MemVolume::make({33, 33, 33}, [](uint64_t, uint64_t, uint64_t) { return 5.0f; });
    const Vec3 col(0.6, 0.3, 0.1);
    FrameSpec s = dvrSpec(tfOf({{0, col, 0.2}, {1, col, 0.2}}), 0, 10);
    s.dvr.earlyTermination = 1;
    s.dvr.preintegrated = true;
    NoShade shade;
    for (double step : {0.5, 1.3, 3.0}) {
        s.dvr.step = step;
        auto ctx = FrameContext::create(s, flat->view());
        ASSERT_TRUE(ctx.ok()) << ctx.message();
        auto acc = flat->access();
        TileRenderer<volume::PointerAccess<float>> r(*ctx, acc);
        auto a = r.traverser().composite(Ray{Vec3(10.3, 12.7, -5), Vec3(0, 0, 1)}, shade);
        ASSERT_TRUE(a.has_value());
        EXPECT_NEAR(a->alpha, 1 - std::pow(0.8, 32.0), 1e-9) << step;
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(a->color[c], col[c] * a->alpha, 1e-9) << step;
    }
    // f = x along an axis ray, a spike of opacity 0.95 and 0.04 voxels wide at f = 15.5: its optical
    // depth is the integral of the extinction over the values the ray passes, once.
    auto ramp = MemVolume::make({32, 8, 8}, [](uint64_t x, uint64_t, uint64_t) { return float(x); });
    auto spike = tfOf({{0, Vec3(1, 0.5, 0), 0}, {0.5 - 0.02 / 31, Vec3(1, 0.5, 0), 0},
                       {0.5, Vec3(1, 0.5, 0), 0.95}, {0.5 + 0.02 / 31, Vec3(1, 0.5, 0), 0},
                       {1, Vec3(1, 0.5, 0), 0}});
    double depth = 0;  // ∫ τ ds over s in voxels, f(s) = s, window [0, 31]
    const int n = 200000;
    for (int i = 0; i < n; ++i) {
        const double v = 15.5 - 0.02 + 0.04 * (i + 0.5) / n;
        depth += -std::log1p(-spike->opacity(v / 31)) * (0.04 / n);
    }
    const double want = -std::expm1(-depth);
    FrameSpec sp = dvrSpec(spike, 0, 31);
    sp.dvr.earlyTermination = 1;
    for (const bool pre : {true, false}) {
        sp.dvr.preintegrated = pre;
        double worst = 0;
        for (double step : {0.5, 0.45, 0.55, 0.6}) {  // sample positions moving past the spike
            sp.dvr.step = step;
            auto ctx = FrameContext::create(sp, ramp->view());
            ASSERT_TRUE(ctx.ok()) << ctx.message();
            auto acc = ramp->access();
            TileRenderer<volume::PointerAccess<float>> r(*ctx, acc);
            auto a = r.traverser().composite(Ray{Vec3(-3, 3.5, 3.5), Vec3(1, 0, 0)}, shade);
            ASSERT_TRUE(a.has_value());
            worst = std::max(worst, std::abs(a->alpha - want));
        }
        if (pre)
            EXPECT_LT(worst, 1e-3) << "pre-integration, want " << want;
        else
            EXPECT_GT(worst, 0.02) << "point samples half a voxel apart miss or overshoot it";
    }
}

TEST(Dvr, ObliqueRayThroughALinearFieldMatchesABruteForceSum) {
    // f = x + 2y − z/2 is trilinear, so every sample's value is exact: the reference sums the
    // samples directly along the ray, with no cells, macrocells or table.
    auto field = [](double x, double y, double z) { return x + 2 * y - z / 2; };
    auto vol = MemVolume::make({24, 20, 28}, [&](uint64_t x, uint64_t y, uint64_t z) {
        return float(field(double(x), double(y), double(z)));
    });
    auto tf = tfOf({{0, Vec3(0, 0, 1), 0}, {0.4, Vec3(0, 1, 0), 0.05}, {0.7, Vec3(1, 0, 0), 0.0},
                    {1, Vec3(1, 1, 1), 0.3}});
    FrameSpec s = dvrSpec(tf, -14, 62);
    s.dvr.earlyTermination = 1;
    s.dvr.step = 0.37;
    auto ctx = FrameContext::create(s, vol->view());
    ASSERT_TRUE(ctx.ok()) << ctx.message();
    auto acc = vol->access();
    TileRenderer<volume::PointerAccess<float>> r(*ctx, acc);
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> u(0, 1);
    int checked = 0;
    for (int i = 0; i < 200; ++i) {
        const Vec3 o(-10 + 5 * u(rng), -8 + 36 * u(rng), -6 + 40 * u(rng));
        const Vec3 target(23 * u(rng), 19 * u(rng), 27 * u(rng));
        const Vec3 dv = target - o;
        const Vec3 d = dv / std::sqrt(dv.x * dv.x + dv.y * dv.y + dv.z * dv.z);
        NoShade shade;
        auto a = r.traverser().composite(Ray{o, d}, shade);
        // Where the ray meets the box [0, 23] x [0, 19] x [0, 27].
        double t0 = 0, t1 = 1e30;
        const double hi[3] = {23, 19, 27};
        for (int k = 0; k < 3; ++k) {
            double ta = (0 - o[k]) / d[k], tb = (hi[k] - o[k]) / d[k];
            if (ta > tb) std::swap(ta, tb);
            t0 = std::max(t0, ta);
            t1 = std::min(t1, tb);
        }
        if (!(t0 < t1)) {
            EXPECT_FALSE(a.has_value() && a->alpha > 0);
            continue;
        }
        ASSERT_TRUE(a.has_value());
        Vec3 C(0.0);
        double A = 0;
        const double alphaOf = 0.37;  // step / unit distance
        for (int k = 0;; ++k) {
            const double t = (k + 0.5) * 0.37;
            if (!(t < t1 - t0)) break;
            const Vec3 p = o + d * (t0 + t);
            const double v = field(p.x, p.y, p.z);
            const double pos = std::clamp((v + 14) / 76, 0.0, 1.0);
            const double op = tf->opacity(pos);
            if (!(op > 0)) continue;
            const double al = 1 - std::pow(1 - op, alphaOf);
            C += tf->color(pos) * ((1 - A) * al);
            A += (1 - A) * al;
        }
        EXPECT_NEAR(a->alpha, A, 1e-9) << i;
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(a->color[c], C[c], 1e-9) << i;
        ++checked;
    }
    EXPECT_GT(checked, 150);
}

TEST(Dvr, TheEmptySpaceTableNeverHidesAnOpaqueValue) {
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> u(0, 1);
    for (int trial = 0; trial < 200; ++trial) {
        // Mostly transparent functions with narrow spikes, some exactly one bin wide or less.
        std::vector<TfPoint> pts{{0, Vec3(0.5), 0}};
        double x = 0;
        while (true) {
            x += 0.0002 + 0.2 * u(rng) * u(rng);
            if (x >= 1) break;
            pts.push_back({x, Vec3(0.5), u(rng) < 0.3 ? u(rng) : 0.0});
        }
        pts.push_back({1, Vec3(0.5), 0});
        auto tf = tfOf(pts);
        DvrTable tab(tf, -3, 7, 0.5, 1, 0.99);
        for (int q = 0; q < 200; ++q) {
            double a = -4 + 12 * u(rng), b = a + 3 * u(rng) * u(rng);
            if (tab.visible(a, b)) continue;
            for (int k = 0; k <= 400; ++k) {
                const double v = a + (b - a) * k / 400.0;
                ASSERT_EQ(tf->opacity(tab.position(v)), 0.0)
                    << "trial " << trial << ": [" << a << ", " << b << "] reported invisible";
            }
        }
    }
    // And it does skip: a function transparent below the middle hides the lower half.
    DvrTable half(tfOf({{0, Vec3(1), 0}, {0.5, Vec3(1), 0}, {1, Vec3(1), 1}}), 0, 100, 0.5, 1, 1);
    EXPECT_FALSE(half.visible(0, 49.9));
    EXPECT_TRUE(half.visible(0, 50.2));
    EXPECT_TRUE(half.visible(70, 80));
    EXPECT_TRUE(half.visible(150, 200));  // beyond the window: the top's opacity
}

// A ball of value up to 100 in a field of low noise: DVR with the noise transparent.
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

TEST(Dvr, SkippingEmptySpaceAndTerminatingEarlyCostLessAndChangeNothingTheyShouldNot) {
    auto vol = ballInNoise();
    auto tf = tfOf({{0, Vec3(0, 0, 0), 0}, {0.2, Vec3(0.2, 0.4, 1), 0}, {0.6, Vec3(1, 0.5, 0.1), 0.15},
                    {1, Vec3(1, 1, 0.9), 0.6}});
    FrameSpec s = dvrSpec(tf, 0, 110);
    s.dvr.earlyTermination = 1;
    RenderCounters withSkip, noSkip, early;
    const auto a = renderAll(s, vol->view(), vol->access(), &withSkip);
    FrameSpec plain = s;
    plain.useMacrocells = false;
    const auto b = renderAll(plain, vol->view(), vol->access(), &noSkip);
    ASSERT_EQ(a.size(), b.size());
    int lit = 0;
    for (size_t i = 0; i < a.size(); ++i) {
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(a[i].rgb[c], b[i].rgb[c], 1e-6) << "pixel " << i;
        lit += a[i].hit();
    }
    EXPECT_GT(lit, 100);
    EXPECT_GT(withSkip.macrocellsSkipped, 0u);
    // Cells with invisible corner ranges take no samples either way; macrocells spare their reads.
    EXPECT_LT(withSkip.cellsVisited, noSkip.cellsVisited);
    EXPECT_LT(withSkip.voxelReads, noSkip.voxelReads);
    EXPECT_EQ(withSkip.shadowRays, 0u);
    // Early termination at 0.99 leaves at most 1 % of the weight to what it cuts off.
    FrameSpec et = s;
    et.dvr.earlyTermination = 0.99;
    FrameSpec dense = s;  // opaque enough for rays to terminate
    dense.dvr.unitDistance = 0.05;
    et.dvr.unitDistance = 0.05;
    RenderCounters denseC;
    const auto full = renderAll(dense, vol->view(), vol->access(), &denseC);
    const auto cut = renderAll(et, vol->view(), vol->access(), &early);
    EXPECT_LT(early.samples, denseC.samples);
    for (size_t i = 0; i < full.size(); ++i)
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(full[i].rgb[c], cut[i].rgb[c], 0.0101) << "pixel " << i;
}

TEST(Dvr, SameImageForAnyThreadCountAndForBatchedAccess) {
    auto vol = ballInNoise();
    FrameSpec s = dvrSpec(nullptr, 0, 0);  // the default ramp over the data range
    s.dvr.lo = 0;
    s.dvr.hi = -1;
    s.dvr.shading = true;
    auto ctx = FrameContext::create(s, vol->view());
    ASSERT_TRUE(ctx.ok()) << ctx.message();
    EXPECT_EQ(effectsName(ctx->effects()), "dvr+shading");
    auto render = [&](unsigned threads) {
        RenderThreadPool pool("dvrtest");
        EXPECT_TRUE(pool.start(threads).ok());
        Framebuffer fb(s.width, s.height);
        auto st = renderFrame<volume::PointerAccess<float>>(
            pool, *ctx, [&](unsigned) { return vol->access(); }, fb);
        EXPECT_TRUE(st.ok()) << st.message();
        std::vector<float> rgb;
        for (int y = 0; y < s.height; ++y)
            for (int x = 0; x < s.width; ++x)
                for (int c = 0; c < 3; ++c) rgb.push_back(fb.at(x, y).rgb[c]);
        return rgb;
    };
    const auto one = render(1);
    EXPECT_EQ(one, render(3));
    const auto batched =
        renderAll(s, vol->view(), testing::BatchedAccess<volume::PointerAccess<float>>(vol->access()));
    ASSERT_EQ(batched.size() * 3, one.size());
    for (size_t i = 0; i < batched.size(); ++i)
        for (int c = 0; c < 3; ++c) ASSERT_EQ(batched[i].rgb[c], one[i * 3 + c]) << "pixel " << i;
    // A colour map alone takes the default opacity ramp (else DVR would show the box's faces).
    FrameSpec cmap = s;
    cmap.dvr.transfer =
        std::make_shared<const TransferFunction>(*TransferFunction::preset("viridis", "tf"));
    auto cctx = FrameContext::create(cmap, vol->view());
    ASSERT_TRUE(cctx.ok()) << cctx.message();
    ASSERT_NE(cctx->dvr(), nullptr);
    EXPECT_DOUBLE_EQ(cctx->dvr()->transfer().opacity(0.5), 0.05);
    EXPECT_EQ(cctx->dvr()->transfer().color(0.5), cmap.dvr.transfer->color(0.5));
    // Shading changes the picture and casts no shadow ray.
    FrameSpec flat = s;
    flat.dvr.shading = false;
    RenderCounters shadedC;
    const auto shaded = renderAll(s, vol->view(), vol->access(), &shadedC);
    const auto unshaded = renderAll(flat, vol->view(), vol->access());
    double diff = 0;
    for (size_t i = 0; i < shaded.size(); ++i) diff += std::abs(shaded[i].rgb[0] - unshaded[i].rgb[0]);
    EXPECT_GT(diff / double(shaded.size()), 1e-3);
    EXPECT_EQ(shadedC.shadowRays, 0u);
    EXPECT_GT(shadedC.samples, 0u);
}

TEST(Dvr, NanVoxelsInFloatDataRenderAsTheWindowsBottom) {
    const float nan = std::numeric_limits<float>::quiet_NaN();
    auto vol = MemVolume::make({20, 18, 22}, [&](uint64_t x, uint64_t y, uint64_t z) {
        return (x + y + z) % 7 == 0 ? nan : float(x + y);
    });
    for (const bool pre : {false, true}) {
        FrameSpec s = dvrSpec(tfOf({{0, Vec3(1, 0, 0), 0.3}, {1, Vec3(0, 0, 1), 0.6}}), 0, 40);
        s.dvr.preintegrated = pre;
        s.dvr.shading = true;
        s.camera.eye = {-20, 9, 30};
        s.camera.target = {10, 9, 11};
        const auto px = renderAll(s, vol->view(), vol->access());
        ASSERT_FALSE(px.empty());
        int lit = 0;
        for (const Pixel& p : px) {
            for (int c = 0; c < 3; ++c) ASSERT_TRUE(std::isfinite(p.rgb[c])) << pre;
            lit += p.hit();
        }
        EXPECT_GT(lit, 50) << pre;
    }
}

TEST(Dvr, MalformedFieldsAreNamed) {
    auto vol = ballInNoise();
    auto expectFail = [&](FrameSpec s, const std::string& want) {
        auto ctx = FrameContext::create(s, vol->view());
        ASSERT_FALSE(ctx.ok()) << want;
        EXPECT_NE(ctx.message().find(want), std::string::npos) << ctx.message();
    };
    FrameSpec s = dvrSpec(nullptr, 0, 100);
    FrameSpec bad = s;
    bad.dvr.step = 0;
    expectFail(bad, "dvr.step: 0 voxels must be in [0.01, 8]");
    bad = s;
    bad.dvr.step = std::nan("");
    expectFail(bad, "dvr.step");
    bad = s;
    bad.dvr.earlyTermination = 1.5;
    expectFail(bad, "dvr.early_termination");
    bad = s;
    bad.dvr.unitDistance = -1;
    expectFail(bad, "dvr.unit_distance");
    bad = s;
    bad.effects = effect::kShadows;
    expectFail(bad, "do not apply to mode \"dvr\"");

    const std::pair<const char*, const char*> scenes[] = {
        {R"({"mode": "dvr", "dvr": {"step": "small"}})", "dvr.step: must be a number"},
        {R"({"mode": "dvr", "dvr": {"shading": 1}})", "dvr.shading: must be true or false"},
        {R"({"mode": "dvr", "dvr": {"window": [5, 1]}})", "must have lo < hi"},
        {R"({"mode": "dvr", "dvr": {"window": [5]}})", "dvr.window: must be [lo, hi]"},
        {R"({"mode": "dvr", "dvr": {"opacity": 1}})", "dvr.opacity: unknown field"},
        {R"({"mode": "volume"})", "known: isosurface, mip, dvr"},
        {R"({"mode": "dvr", "transfer_function": {"points": [[0, 0, 0, 0, 0.5], [1, 1, 1, 1, 2]]}})",
         "transfer_function.points[1]: opacity 2"},
    };
    for (const auto& [text, want] : scenes) {
        auto sc = parseScene(std::string(text), std::string("s.json"));
        ASSERT_FALSE(sc.ok()) << text;
        EXPECT_NE(sc.message().find(want), std::string::npos) << text << " -> " << sc.message();
    }
    auto ok = parseScene(
        std::string(R"({"mode": "dvr", "dvr": {"step": 0.25, "shading": true, "window": [10, 90]},
            "transfer_function": {"colormap": "viridis", "opacity": [[0, 0], [1, 0.5]]}})"),
        std::string("s.json"));
    ASSERT_TRUE(ok.ok()) << ok.message();
    EXPECT_EQ(ok->frame.mode, Mode::kDvr);
    EXPECT_EQ(ok->frame.dvr.step, 0.25);
    EXPECT_TRUE(ok->frame.dvr.shading);
    ASSERT_TRUE(ok->frame.dvr.transfer);
    EXPECT_DOUBLE_EQ(ok->frame.dvr.transfer->opacity(0.5), 0.25);
}

}  // namespace
}  // namespace vmdsm::render
