// The page's "Record" button writes a session file (docs/viewer.md, "Session files"); `vmdsm
// session` must replay it. tests/viewer/data/recorded_session.json is a real recording from the
// page (the browser test checks that fresh recordings still have its keys); here it goes through
// the cluster's session parser, the one `vmdsm session` uses.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "cluster/session.h"
#include "render/image_io.h"
#include "render/scene.h"
#include "testutil/files.h"
#include "testutil/programs.h"
#include "viewer/scene_export.h"
#include "viewer/tile_renderer_source.h"

namespace vmdsm::viewer {
namespace {

TEST(SessionFormat, ThePagesRecordingParsesAsASessionForVmdsmSession) {
    const std::string path = std::string(VMDSM_SOURCE_DIR) + "/tests/viewer/data/recorded_session.json";
    std::ifstream in(path);
    ASSERT_TRUE(in) << path;
    std::stringstream text;
    text << in.rdbuf();
    auto s = cluster::parseSession(text.str(), "recorded_session.json");
    ASSERT_TRUE(s.ok()) << s.message();
    ASSERT_EQ(s->frames.size(), 4u);
    const auto& f = s->frames[0];
    EXPECT_DOUBLE_EQ(f.camera.eye.x, 28.04728724113255);
    EXPECT_DOUBLE_EQ(f.camera.target.z, 31.5);
    EXPECT_DOUBLE_EQ(f.camera.up.z, 0.8623341802877382);
    EXPECT_DOUBLE_EQ(f.camera.fovDeg, 35);
    EXPECT_DOUBLE_EQ(f.isovalue, 38.64);
    EXPECT_EQ(f.timestep, 0);
    EXPECT_DOUBLE_EQ(s->frames[3].camera.eye.x, 34.49303025153063);
}

// A recording's "scene" is the look of its view: `vmdsm session` replays the recording with its
// transfer function, mode, windows and surfaces, and the frame it renders is the viewer's.
TEST(SessionFormat, ARecordingReplaysWithItsSceneAsTheViewerShowedIt) {
    testutil::TempDir dir;
    const std::string data = dir.file("torus.vmdsm");
    const std::string make = std::string(VIEWER_TEST_VOLUME_TOOL) + " " + data + " 48 > /dev/null";
    ASSERT_EQ(std::system(make.c_str()), 0) << make;
    auto source = TileRendererSource::open(data, 2);
    ASSERT_TRUE(source.ok()) << source.message();
    const DataInfo& info = (*source)->info();

    ViewState dvr = defaultView(info, (*source)->histogram(), 80, 60);
    dvr.mode = RenderMode::kDvr;
    dvr.transfer.colormap = "viridis";
    dvr.transfer.opacity = {{0.0, 0.0}, {0.35, 0.0}, {0.6, 0.8}, {1.0, 0.4}};
    dvr.dvr.window = {info.valueMin + 5, info.valueMax - 10};
    dvr.dvr.preintegrated = true;
    ViewState iso = defaultView(info, (*source)->histogram(), 80, 60);
    iso.effects.shadows = true;
    iso.surfaces = {{0.5 * iso.isovalue, {0.2, 0.5, 0.9}}};
    ViewState mip = dvr;
    mip.mode = RenderMode::kMip;
    mip.mip.window = {info.valueMin, 0.6 * info.valueMax};

    const auto replay = [&](const ViewState& v, bool withScene, const std::string& name) {
        nlohmann::json doc{{"format", "vmdsm-session"}, {"version", 1}, {"source", "vmdsm view"},
                           {"width", v.width}, {"height", v.height}};
        if (withScene) doc["scene"] = sceneJson(v, "torus.vmdsm");
        doc["frames"] = nlohmann::json::array(
            {nlohmann::json{{"t", 0}, {"camera", toJson(v.camera)}, {"isovalue", v.isovalue}, {"timestep", 0}}});
        // The scene parses as a scene file and gives fromView's look back.
        if (withScene) {
            auto sc = render::parseScene(doc["scene"], dir.file(name));
            EXPECT_TRUE(sc.ok()) << sc.message();
        }
        testutil::writeFile(dir.file(name), doc.dump(1));
        const std::string out = dir.file(name + ".png");
        const auto r = testutil::runVmdsm(dir, "session --dataset " + data + " --session " + dir.file(name) +
                                                   " --width " + std::to_string(v.width) + " --height " +
                                                   std::to_string(v.height) + " -o " + out + " -q");
        EXPECT_EQ(r.status, 0) << r.err;
        auto img = render::readImage(out);
        EXPECT_TRUE(img.ok()) << img.message();
        return img.ok() ? *img : render::Image{};
    };
    const auto viewerFrame = [&](const ViewState& v) {
        std::atomic<bool> cancel{false};
        auto f = (*source)->render(v, cancel);
        EXPECT_TRUE(f.ok() && f->has_value());
        return f.ok() && f->has_value() ? std::move(**f) : Frame{};
    };
    // Largest difference (0..255) between the replay's image and the viewer's frame.
    const auto maxDiff = [](const render::Image& img, const Frame& f) {
        EXPECT_EQ(uint32_t(img.width), f.width);
        EXPECT_EQ(uint32_t(img.height), f.height);
        if (uint32_t(img.width) != f.width || uint32_t(img.height) != f.height || img.channels < 3) return 255;
        int worst = 0;
        for (int y = 0; y < img.height; ++y)
            for (int x = 0; x < img.width; ++x)
                for (int c = 0; c < 3; ++c) {
                    const int a = int(std::lround(img.at(x, y, c) * 255.0f));
                    const int b = f.rgb[(size_t(y) * f.width + size_t(x)) * 3 + size_t(c)];
                    worst = std::max(worst, std::abs(a - b));
                }
        return worst;
    };
    int n = 0;
    for (const ViewState* v : {&dvr, &iso, &mip}) {
        SCOPED_TRACE("view " + std::to_string(n++) + ": " + std::string(modeName(v->mode)));
        const Frame shown = viewerFrame(*v);
        const render::Image withScene = replay(*v, true, "with_scene_" + std::to_string(n) + ".json");
        // PNG rounding on the way out may differ by one step from the viewer's.
        EXPECT_LE(maxDiff(withScene, shown), 1);
        // Without the scene the replay is a plain isosurface: far from a DVR or MIP frame, and
        // without the added surface and the shadows for the isosurface.
        const render::Image plain = replay(*v, false, "plain_" + std::to_string(n) + ".json");
        EXPECT_GT(maxDiff(plain, shown), 20);
    }
}

}  // namespace
}  // namespace vmdsm::viewer
