// Antialiasing (FrameSpec::samplesPerPixel, pixel_samples.h): the sample positions are
// stratified in 2D and in each axis, fixed per pixel and different between pixels; N rays per
// pixel average to a pixel between its samples' colours; the image is the same for any thread
// count and for batched access; a bad count is named.
#include "render/pixel_samples.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <set>

#include "render/scene.h"
#include "render/thread_pool.h"
#include "render/tile_renderer.h"
#include "test_volumes.h"

namespace vmdsm::render {
namespace {

using testing::MemVolume;
using PA = volume::PointerAccess<float>;

TEST(PixelSamples, AreStratifiedInsideThePixelAndFixedPerPixel) {
    for (uint32_t n : {1u, 2u, 4u, 5u, 9u, 16u, 17u, 64u}) {
        SCOPED_TRACE(n);
        const uint32_t m = std::max<uint32_t>(1, uint32_t(std::sqrt(double(n))));
        for (int px = 0; px < 6; ++px) {
            std::set<uint32_t> rowsY, colsX;
            std::multiset<uint32_t> cellsX;
            for (uint32_t s = 0; s < n; ++s) {
                const PixelOffset o = pixelSample(s, n, px, 3 * px + 1);
                ASSERT_GE(o.x, 0.0);
                ASSERT_LT(o.x, 1.0);
                ASSERT_GE(o.y, 0.0);
                ASSERT_LT(o.y, 1.0);
                rowsY.insert(uint32_t(o.y * n));  // n strata in y: one sample each
                cellsX.insert(uint32_t(o.x * m));
                const PixelOffset again = pixelSample(s, n, px, 3 * px + 1);
                EXPECT_EQ(o.x, again.x);
                EXPECT_EQ(o.y, again.y);
            }
            EXPECT_EQ(rowsY.size(), size_t(n));
            // m strata in x, each holding ⌊n/m⌋ or ⌈n/m⌉ samples.
            for (uint32_t c = 0; c < m; ++c) {
                EXPECT_GE(cellsX.count(c), size_t(n / m)) << c;
                EXPECT_LE(cellsX.count(c), size_t((n + m - 1) / m)) << c;
            }
        }
    }
    // Neighbouring pixels get different patterns.
    const PixelOffset a = pixelSample(0, 16, 10, 10), b = pixelSample(0, 16, 11, 10);
    EXPECT_FALSE(a.x == b.x && a.y == b.y);
}

std::unique_ptr<MemVolume> ball() {
    return MemVolume::make({24, 24, 24}, [](uint64_t x, uint64_t y, uint64_t z) {
        return float(std::sqrt(std::pow(x - 11.5, 2) + std::pow(y - 12.0, 2) + std::pow(z - 11.0, 2)));
    });
}

FrameSpec ballScene() {
    FrameSpec s;
    s.width = 28;
    s.height = 22;
    s.tileSize = 8;
    s.camera.eye = {-25, 10, 30};
    s.camera.target = {11.5, 12, 11};
    s.camera.up = {0, 0, 1};
    s.surfaces = {Surface{8, Vec3(0.9, 0.7, 0.4)}};  // distance 8: inside is outside the ball
    s.effects = effect::kPhong | effect::kShadows;
    return s;
}

Framebuffer renderWith(const FrameSpec& s, const MemVolume& vol, unsigned threads,
                       RenderCounters* k = nullptr) {
    auto ctx = FrameContext::create(s, vol.view());
    EXPECT_TRUE(ctx.ok()) << ctx.message();
    Framebuffer fb(s.width, s.height);
    if (!ctx.ok()) return fb;
    RenderThreadPool pool("aa");
    EXPECT_TRUE(pool.start(threads).ok());
    auto st = renderFrame<PA>(pool, *ctx, [&](unsigned) { return vol.access(); }, fb);
    EXPECT_TRUE(st.ok()) << st.message();
    if (k && st.ok()) *k = st->counters;
    return fb;
}

TEST(PixelSamples, SupersampledImagesAreTheSameForAnyThreadsAndBatchedAccess) {
    auto vol = ball();
    FrameSpec s = ballScene();
    s.samplesPerPixel = 9;
    RenderCounters k1;
    const Framebuffer one = renderWith(s, *vol, 1, &k1);
    EXPECT_EQ(k1.primaryRays, uint64_t(9 * s.width * s.height));
    EXPECT_TRUE(one.identical(renderWith(s, *vol, 3)));
    auto ctx = FrameContext::create(s, vol->view());
    ASSERT_TRUE(ctx.ok());
    testing::BatchedAccess<PA> batched(vol->access());
    TileRenderer<testing::BatchedAccess<PA>> r(*ctx, batched);
    Framebuffer fb(s.width, s.height);
    for (int i = 0; i < ctx->numTiles(); ++i) r.render(ctx->tile(i), fb);
    EXPECT_TRUE(one.identical(fb));
    EXPECT_GT(batched.batches, 0u);
    // Packets fall back to the scalar path with several samples: the same image.
    FrameSpec pk = s;
    pk.packets = true;
    EXPECT_TRUE(one.identical(renderWith(pk, *vol, 2)));
    // A transparent scene supersamples too.
    FrameSpec t = s;
    t.surfaces.push_back(Surface{4, Vec3(0.2, 0.5, 0.9), 0.4});
    EXPECT_TRUE(renderWith(t, *vol, 1).identical(renderWith(t, *vol, 3)));
}

TEST(PixelSamples, EdgesGetIntermediateColoursAndFlatRegionsKeepTheirs) {
    auto vol = ball();
    FrameSpec s = ballScene();
    s.effects = effect::kNone;
    s.ambient = 1;  // flat: every hit pixel has the surface's colour, every miss the background
    s.diffuse = 0;
    const Framebuffer single = renderWith(s, *vol, 2);
    s.samplesPerPixel = 16;
    const Framebuffer aa = renderWith(s, *vol, 2);
    const Vec3 fg = s.surfaces[0].color, bg = s.background;
    size_t between = 0;
    for (size_t i = 0; i < aa.pixels().size(); ++i) {
        const float* c = aa.pixels()[i].rgb;
        // Every antialiased pixel is a mix w·fg + (1 - w)·bg with w a multiple of 1/16.
        const double w = (c[0] - bg[0]) / (fg[0] - bg[0]);
        EXPECT_NEAR(w * 16, std::round(w * 16), 1e-4) << i;
        for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(c[ch], bg[ch] + w * (fg[ch] - bg[ch]), 1e-5);
        if (w > 0.01 && w < 0.99) ++between;
    }
    EXPECT_GT(between, 10u) << "the silhouette is not smoothed";
    EXPECT_LT(between, aa.pixels().size() / 2);
    // A single sample gives only the two colours.
    for (const Pixel& p : single.pixels())
        EXPECT_TRUE(p.rgb[0] == float(fg[0]) || p.rgb[0] == float(bg[0]));
}

TEST(PixelSamples, ABadCountIsNamed) {
    auto vol = ball();
    FrameSpec s = ballScene();
    for (int n : {0, -3, 257}) {
        s.samplesPerPixel = n;
        auto c = FrameContext::create(s, vol->view());
        ASSERT_FALSE(c.ok()) << n;
        EXPECT_NE(c.message().find("samples_per_pixel: " + std::to_string(n) + " must be in 1..256"),
                  std::string::npos)
            << c.message();
    }
    const std::pair<const char*, const char*> bad[] = {
        {R"({"isovalue": 1, "samples_per_pixel": 0})", "samples_per_pixel: 0 must be in 1..256"},
        {R"({"isovalue": 1, "samples_per_pixel": 100000000000})",
         "samples_per_pixel: 100000000000 must be in 1..256"},
        {R"({"isovalue": 1, "samples_per_pixel": 2.5})", "samples_per_pixel: must be an integer"},
        {R"({"isovalue": 1, "samples_per_pixel": "4"})", "samples_per_pixel: must be an integer"},
    };
    for (const auto& [json, want] : bad) {
        auto sc = parseScene(std::string(json), "a.json");
        ASSERT_FALSE(sc.ok()) << json;
        EXPECT_NE(sc.message().find(std::string("a.json: ") + want), std::string::npos)
            << sc.message();
    }
    auto ok = parseScene(std::string(R"({"isovalue": 1, "samples_per_pixel": 16})"), "a.json");
    ASSERT_TRUE(ok.ok()) << ok.message();
    EXPECT_EQ(ok->frame.samplesPerPixel, 16);
}

}  // namespace
}  // namespace vmdsm::render
