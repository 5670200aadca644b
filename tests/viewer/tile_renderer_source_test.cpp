// The viewer's frames from render::TileRenderer over a generated dataset, and the shared source
// helpers.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <thread>

#include "viewer/image_codec.h"
#include "viewer/tile_renderer_source.h"

namespace vmdsm::viewer {
namespace {

namespace fs = std::filesystem;

class TileRendererSourceTest : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        dir_ = fs::temp_directory_path() / ("vmdsm_viewer_test_" + std::to_string(::getpid()));
        fs::create_directories(dir_);
        path_ = (dir_ / "torus.vmdsm").string();
        const std::string cmd = std::string(VIEWER_TEST_VOLUME_TOOL) + " " + path_ + " 48 > /dev/null";
        ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
    }
    static void TearDownTestSuite() { fs::remove_all(dir_); }

    static std::unique_ptr<TileRendererSource> open(unsigned threads = 2) {
        auto s = TileRendererSource::open(path_, threads);
        EXPECT_TRUE(s.ok()) << s.message();
        return s.ok() ? std::move(*s) : nullptr;
    }
    static Frame render(TileRendererSource& s, const ViewState& v) {
        std::atomic<bool> cancel{false};
        auto r = s.render(v, cancel);
        EXPECT_TRUE(r.ok()) << r.message();
        EXPECT_TRUE(r->has_value());
        return std::move(**r);
    }
    static double meanAbsDiff(const Frame& a, const Frame& b) {
        EXPECT_EQ(a.rgb.size(), b.rgb.size());
        double s = 0;
        for (size_t i = 0; i < a.rgb.size(); ++i) s += std::abs(int(a.rgb[i]) - int(b.rgb[i]));
        return s / double(a.rgb.size());
    }
    static ViewState view(const TileRendererSource& s) { return defaultView(s.info(), s.histogram(), 96, 72); }

    static inline fs::path dir_;
    static inline std::string path_;
};

TEST_F(TileRendererSourceTest, DescribesTheDataAndItsHistogram) {
    auto s = open();
    ASSERT_TRUE(s);
    EXPECT_EQ(s->info().name, "torus.vmdsm");
    EXPECT_EQ(s->info().dims, (volume::Dims3{48, 48, 48}));
    EXPECT_EQ(s->info().voxelType, "uint8");
    uint64_t total = 0;
    for (auto c : s->histogram().counts) total += c;
    EXPECT_EQ(total, 48u * 48 * 48);
    const double otsu = otsuThreshold(s->histogram());
    EXPECT_GT(otsu, s->info().valueMin);
    EXPECT_LT(otsu, s->info().valueMax);
    EXPECT_NE(s->description().find("TileRenderer"), std::string::npos);
}

TEST_F(TileRendererSourceTest, RendersTheSurfaceAndReactsToEveryParameter) {
    auto s = open();
    ASSERT_TRUE(s);
    const ViewState v = view(*s);
    const Frame base = render(*s, v);
    ASSERT_EQ(base.width, 96u);
    ASSERT_EQ(base.height, 72u);
    // The centre of the default view hits the torus: not the background of the corner.
    const auto px = [&](const Frame& f, uint32_t x, uint32_t y) { return f.rgb[(size_t(y) * f.width + x) * 3]; };
    EXPECT_NE(px(base, 48, 36) / 8, px(base, 0, 0) / 8);
    EXPECT_GT(base.stats.rays, 0u);
    EXPECT_GT(base.stats.cells, 0u);
    EXPECT_EQ(base.stats.shadowRays, 0u);  // effects off cost nothing
    ASSERT_EQ(base.stats.nodes.size(), 1u);

    ViewState orbit = v;
    orbit.camera.eye = {orbit.camera.eye[1], orbit.camera.eye[0], orbit.camera.eye[2] + 10};
    ViewState iso = v;
    iso.isovalue = v.isovalue * 0.5;
    ViewState mip = v;
    mip.mode = RenderMode::kMip;
    ViewState shadows = v;
    shadows.effects.shadows = true;
    ViewState highlights = v;
    highlights.effects.highlights = true;
    ViewState cue = v;
    cue.effects.depthCue = true;
    ViewState tiles = v;
    tiles.diagnostic = DiagnosticView::kTiles;
    ViewState bricks = v;
    bricks.diagnostic = DiagnosticView::kBricks;
    for (const ViewState* w : {&orbit, &iso, &mip, &shadows, &highlights, &cue, &tiles, &bricks})
        EXPECT_GT(meanAbsDiff(base, render(*s, *w)), 0.05) << toJson(*w).dump();
    EXPECT_GT(render(*s, shadows).stats.shadowRays, 0u);
}

TEST_F(TileRendererSourceTest, AMipIgnoresTheShadingEffectsTheViewStillHolds) {
    // The page keeps its effect toggles while it shows a MIP (for the way back to the
    // isosurface); the frame must render, identical to a MIP without them, not fail.
    auto s = open();
    ASSERT_TRUE(s);
    ViewState mip = view(*s);
    mip.mode = RenderMode::kMip;
    ViewState mipWithEffects = mip;
    mipWithEffects.effects = {true, true, true};
    EXPECT_EQ(TileRendererSource::fromView(mipWithEffects).effects, render::effect::kNone);
    const Frame plain = render(*s, mip), withEffects = render(*s, mipWithEffects);
    EXPECT_EQ(plain.rgb, withEffects.rgb);
    EXPECT_EQ(withEffects.stats.shadowRays, 0u);
}

TEST_F(TileRendererSourceTest, DvrRendersAndReactsToEverySetting) {
    auto s = open();
    ASSERT_TRUE(s);
    ViewState dvr = view(*s);
    dvr.mode = RenderMode::kDvr;
    const render::FrameSpec spec = TileRendererSource::fromView(dvr);
    EXPECT_EQ(spec.mode, render::Mode::kDvr);
    ASSERT_TRUE(spec.dvr.transfer);
    EXPECT_EQ(spec.dvr.transfer, spec.mip.transfer);  // one transfer function for both modes
    EXPECT_EQ(spec.dvr.lo, s->info().valueMin);
    EXPECT_EQ(spec.dvr.hi, s->info().valueMax);
    // The page's opacity curve, and the colour map's colours.
    EXPECT_DOUBLE_EQ(spec.dvr.transfer->opacity(1.0), 1.0);
    EXPECT_DOUBLE_EQ(spec.dvr.transfer->opacity(0.0), 0.0);

    const Frame base = render(*s, dvr);
    const Frame iso = render(*s, view(*s));
    ViewState mip = dvr;
    mip.mode = RenderMode::kMip;
    EXPECT_GT(meanAbsDiff(base, iso), 0.05);
    EXPECT_GT(meanAbsDiff(base, render(*s, mip)), 0.05);
    // Not blank: the torus is there.
    ViewState empty = dvr;
    empty.transfer.opacity = {{0.0, 0.0}, {1.0, 0.0}};
    EXPECT_GT(meanAbsDiff(base, render(*s, empty)), 0.5);

    ViewState colormap = dvr;
    colormap.transfer.colormap = "viridis";
    ViewState curve = dvr;
    curve.transfer.opacity = {{0.0, 0.0}, {0.3, 0.0}, {0.5, 0.9}, {0.7, 0.0}, {1.0, 0.0}};
    ViewState window = dvr;
    window.dvr.window = {s->info().valueMin, s->info().valueMin + 0.6 * (s->info().valueMax - s->info().valueMin)};
    ViewState step = dvr;
    step.dvr.step = 2.0;
    ViewState method = dvr;
    method.dvr.preintegrated = true;
    ViewState shading = dvr;
    shading.dvr.shading = true;
    for (const ViewState* w : {&colormap, &curve, &window, &step, &method, &shading})
        EXPECT_GT(meanAbsDiff(base, render(*s, *w)), 0.02) << toJson(*w).dump();
    const render::FrameSpec ps = TileRendererSource::fromView(method);
    EXPECT_TRUE(ps.dvr.preintegrated);
    EXPECT_EQ(TileRendererSource::fromView(shading).allEffects(),
              render::effect::kDvr | render::effect::kGradientShading);
    EXPECT_EQ(TileRendererSource::fromView(step).dvr.step, 2.0);
}

TEST_F(TileRendererSourceTest, MipTakesTheTransferFunctionAndItsOwnWindow) {
    auto s = open();
    ASSERT_TRUE(s);
    ViewState mip = view(*s);
    mip.mode = RenderMode::kMip;
    const Frame base = render(*s, mip);
    ViewState colormap = mip;
    colormap.transfer.colormap = "hot";
    ViewState window = mip;
    window.mip.window = {s->info().valueMin, s->info().valueMin + 0.5 * (s->info().valueMax - s->info().valueMin)};
    ViewState dvrWindow = mip;  // the DVR window is not the MIP's
    dvrWindow.dvr.window = window.mip.window;
    EXPECT_GT(meanAbsDiff(base, render(*s, colormap)), 0.05);
    EXPECT_GT(meanAbsDiff(base, render(*s, window)), 0.05);
    EXPECT_EQ(base.rgb, render(*s, dvrWindow).rgb);
    EXPECT_EQ(TileRendererSource::fromView(window).mip.hi, window.mip.window.hi);
}

TEST_F(TileRendererSourceTest, DvrIgnoresTheSurfaceEffectsTheViewStillHolds) {
    auto s = open();
    ASSERT_TRUE(s);
    ViewState dvr = view(*s);
    dvr.mode = RenderMode::kDvr;
    ViewState withEffects = dvr;
    withEffects.effects = {true, true, true};
    EXPECT_EQ(TileRendererSource::fromView(withEffects).effects, render::effect::kNone);
    const Frame plain = render(*s, dvr), fx = render(*s, withEffects);
    EXPECT_EQ(plain.rgb, fx.rgb);
    EXPECT_EQ(fx.stats.shadowRays, 0u);
}

TEST_F(TileRendererSourceTest, AddedSurfacesFollowTheFirstInTheirColours) {
    auto s = open();
    ASSERT_TRUE(s);
    const ViewState v = view(*s);
    ViewState two = v;
    // A surface inside the torus's shell (a higher isovalue than the slider's), and one outside.
    const double top = s->info().valueMax;
    two.surfaces = {{0.5 * (v.isovalue + top), {0.2, 0.4, 1.0}}, {0.5 * v.isovalue, {0.1, 0.9, 0.3}}};
    const render::FrameSpec spec = TileRendererSource::fromView(two);
    ASSERT_EQ(spec.surfaces.size(), 3u);
    EXPECT_EQ(spec.surfaces[0].isovalue, v.isovalue);
    EXPECT_EQ(spec.surfaces[1].isovalue, two.surfaces[0].isovalue);
    EXPECT_EQ(spec.surfaces[2].color, render::Vec3(0.1, 0.9, 0.3));
    EXPECT_GT(meanAbsDiff(render(*s, v), render(*s, two)), 0.05);
    ViewState recoloured = two;
    recoloured.surfaces[1].color = {1.0, 0.1, 0.1};
    EXPECT_GT(meanAbsDiff(render(*s, two), render(*s, recoloured)), 0.05);
    // MIP and DVR do not draw surfaces: the same frames with or without them.
    ViewState dvr = v, dvrTwo = two;
    dvr.mode = dvrTwo.mode = RenderMode::kDvr;
    EXPECT_EQ(render(*s, dvr).rgb, render(*s, dvrTwo).rgb);
}

TEST_F(TileRendererSourceTest, SameImageForAnyThreadCount) {
    auto one = open(1), three = open(3);
    ASSERT_TRUE(one && three);
    ViewState v = view(*one);
    v.effects = {true, true, true};
    EXPECT_EQ(render(*one, v).rgb, render(*three, v).rgb);
}

TEST_F(TileRendererSourceTest, ScaleRendersFewerPixels) {
    auto s = open();
    ASSERT_TRUE(s);
    ViewState v = view(*s);
    v.scale = 0.25;
    const Frame f = render(*s, v);
    EXPECT_EQ(f.width, 24u);
    EXPECT_EQ(f.height, 18u);
}

TEST_F(TileRendererSourceTest, ACancelledFrameReturnsNothing) {
    auto s = open();
    ASSERT_TRUE(s);
    std::atomic<bool> cancel{true};
    auto r = s->render(view(*s), cancel);
    ASSERT_TRUE(r.ok());
    EXPECT_FALSE(r->has_value());
}

TEST_F(TileRendererSourceTest, AWaitingFrameGivesUpWhenCancelledWhileAnotherRenders) {
    auto s = open(1);
    ASSERT_TRUE(s);
    ViewState big = defaultView(s->info(), s->histogram(), 1600, 1200);
    big.effects = {true, true, true};
    std::atomic<bool> never{false};
    std::thread first([&] { (void)s->render(big, never); });
    std::this_thread::sleep_for(std::chrono::milliseconds(30));  // `first` holds the pool
    std::atomic<bool> cancel{false};
    std::thread canceller([&] {
        std::this_thread::sleep_for(std::chrono::milliseconds(30));
        cancel.store(true);
    });
    const auto t0 = std::chrono::steady_clock::now();
    auto r = s->render(view(*s), cancel);
    const auto waited = std::chrono::steady_clock::now() - t0;
    canceller.join();
    first.join();
    ASSERT_TRUE(r.ok());
    EXPECT_FALSE(r->has_value());
    EXPECT_LT(waited, std::chrono::milliseconds(500));
}

TEST_F(TileRendererSourceTest, CameraInsideTheVolumeAndFarAway) {
    auto s = open();
    ASSERT_TRUE(s);
    ViewState v = view(*s);
    v.camera.eye = {24, 24, 24};
    v.camera.target = {47, 24, 24};
    const Frame inside = render(*s, v);
    EXPECT_EQ(inside.rgb.size(), 96u * 72 * 3);
    v.camera.eye = {1e6, 1e6, 1e6};
    v.camera.target = {24, 24, 24};
    v.camera.fovY = 1;
    render(*s, v);  // terminates, no crash
}

TEST_F(TileRendererSourceTest, RefusesMissingFiles) {
    auto s = TileRendererSource::open((dir_ / "missing.vmdsm").string(), 1);
    ASSERT_FALSE(s.ok());
    EXPECT_NE(s.message().find("missing.vmdsm"), std::string::npos);
}

TEST(ImageCodec, JpegAndPngHaveTheirSignatures) {
    std::vector<uint8_t> rgb(32 * 16 * 3);
    for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = uint8_t(i * 7);
    auto j = encodeJpeg(rgb.data(), 32, 16, 85);
    ASSERT_TRUE(j.ok()) << j.message();
    ASSERT_GT(j->size(), 4u);
    EXPECT_EQ((*j)[0], 0xFF);
    EXPECT_EQ((*j)[1], 0xD8);
    EXPECT_EQ((*j)[j->size() - 2], 0xFF);
    EXPECT_EQ((*j)[j->size() - 1], 0xD9);
    auto p = encodePng(rgb.data(), 32, 16);
    ASSERT_TRUE(p.ok()) << p.message();
    const uint8_t sig[] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
    ASSERT_GT(p->size(), 8u);
    EXPECT_TRUE(std::equal(sig, sig + 8, p->begin()));
    EXPECT_FALSE(encodeJpeg(rgb.data(), 0, 16, 85).ok());
    EXPECT_FALSE(encodeJpeg(rgb.data(), 32, 16, 0).ok());
}

}  // namespace
}  // namespace vmdsm::viewer
