// `vmdsm render DATASET -o out.png`: no scene file. The defaults are the viewer's isovalue (Otsu's
// threshold, computed here with the viewer's own code), the framing of the data's bounds and a
// key and a fill light; each scene field can be given as an option instead, and an option satisfies a field
// the scene requires (the image from options equals the image from a scene file, byte for byte);
// a file that is not a bricked dataset gets the hint "run vmdsm brick first".
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>

#include "testutil/files.h"
#include "testutil/programs.h"
#include "viewer/frame_source.h"
#include "volume/bricked_volume.h"

namespace vmdsm {
namespace {

namespace fs = std::filesystem;

using namespace vmdsm::testutil;

// The value printed after `key` on its line of vmdsm render's report ("isovalues    74 (Otsu").
std::string reported(const std::string& out, const std::string& key) {
    std::istringstream in(out);
    std::string line;
    while (std::getline(in, line))
        if (line.rfind(key, 0) == 0) {
            std::istringstream l(line.substr(key.size()));
            std::string v;
            l >> v;
            return v;
        }
    return "";
}

class RenderDefaults : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        shared_ = new TempDir();
        // A ball with a soft edge over a background: a histogram with two modes, so Otsu's
        // threshold lies between them.
        const RunResult g = runVmdsm(*shared_, "gen sphere --cube 24 --type float32 --radius 7 "
                                               "--quiet -o " + shared_->file("ball.vmdsm"));
        ASSERT_EQ(g.status, 0) << g.err;
    }
    static void TearDownTestSuite() {
        delete shared_;
        shared_ = nullptr;
    }
    static std::string ball() { return shared_->file("ball.vmdsm"); }
    RunResult render(const std::string& args) { return runVmdsm(dir_, "render " + args); }

    static TempDir* shared_;
    TempDir dir_;
};
TempDir* RenderDefaults::shared_ = nullptr;

TEST_F(RenderDefaults, ADatasetAloneRendersAtTheViewersIsovalue) {
    const std::string png = dir_.file("ball.png");
    const RunResult r = render(ball() + " -o " + png + " --width 40 --height 32");
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_TRUE(fs::exists(png));
    EXPECT_NE(r.out.find("Otsu"), std::string::npos) << r.out;
    EXPECT_EQ(r.out.find("scene        none"), r.out.find("scene        ")) << r.out;

    auto vol = volume::BrickedVolume::open(ball());
    ASSERT_TRUE(vol) << vol.message();
    char want[64];
    std::snprintf(want, sizeof want, "%g", viewer::otsuThreshold(viewer::computeHistogram(*vol)));
    EXPECT_EQ(reported(r.out, "isovalues"), want) << r.out;
    // Framed: the surface is in view and does not fill the frame.
    const std::string hits = reported(r.out, "  hits");
    ASSERT_FALSE(hits.empty()) << r.out;
    EXPECT_GT(std::stoul(hits), 40u);
    EXPECT_LT(std::stoul(hits), 40u * 32u);

    // --dataset alone is the same frame.
    const std::string png2 = dir_.file("ball2.png");
    const RunResult d = render("--dataset " + ball() + " -o " + png2 + " --width 40 --height 32");
    ASSERT_EQ(d.status, 0) << d.err;
    EXPECT_EQ(readFile(png2), readFile(png));
}

TEST_F(RenderDefaults, AnOptionSatisfiesTheScenesMissingIsovalue) {
    writeFile(dir_.file("noiso.json"), R"({"dataset": ")" + ball() +
                                           R"(", "image": {"width": 32, "height": 32}})");
    const RunResult given = render(dir_.file("noiso.json") + " -o " + dir_.file("a.png") +
                                   " --isovalue 0.25");
    ASSERT_EQ(given.status, 0) << given.err;
    EXPECT_EQ(reported(given.out, "isovalues"), "0.25") << given.out;
    // Without the option the scene gets the data's Otsu threshold, as with no scene at all.
    const RunResult otsu = render(dir_.file("noiso.json") + " -o " + dir_.file("b.png"));
    ASSERT_EQ(otsu.status, 0) << otsu.err;
    const RunResult none = render(ball() + " -o " + dir_.file("c.png") + " --width 32 --height 32");
    ASSERT_EQ(none.status, 0) << none.err;
    EXPECT_EQ(reported(otsu.out, "isovalues"), reported(none.out, "isovalues"));
    EXPECT_EQ(readFile(dir_.file("b.png")), readFile(dir_.file("c.png")));
}

// Each scene field, once from a scene file and once from options: the same image.
TEST_F(RenderDefaults, EverySceneFieldCanComeFromAnOption) {
    struct Case {
        const char* name;
        std::string scene, options;
    };
    const Case cases[] = {
        {"surfaces",
         R"({"surfaces": [{"isovalue": 0.1, "color": [0.2, 0.6, 0.9]}, {"isovalue": 0.6}],
             "camera": {"eye": [40, -30, 25], "target": [11, 12, 11.5], "up": [0, 0, 1],
                        "fovy": 35},
             "image": {"width": 40, "height": 36, "tile": 8},
             "lights": [{"type": "point", "position": [30, -20, 40], "color": [1, 0.9, 0.8],
                         "intensity": 1.3},
                        {"type": "directional", "direction": [-1, 1, -1]}],
             "ambient": 0.2, "diffuse": 0.7, "effects": ["phong", "shadows", "depth_cue"],
             "phong": {"specular": 0.6, "shininess": 12},
             "depth_cue": {"start": 30, "end": 60, "strength": 0.5, "color": [0.3, 0.3, 0.3]},
             "background": [0.1, 0.2, 0.3], "method": "linear", "view": "shaded",
             "macrocells": false, "shadow_bias": 0.1})",
         "--isovalue 0.1,0.6 --color 0.2,0.6,0.9 --eye 40,-30,25 --target 11,12,11.5 --up 0,0,1 "
         "--fov 35 --width 40 --height 36 --tile 8 "
         "--light point:30,-20,40:1.3:1,0.9,0.8 --light directional:-1,1,-1 --ambient 0.2 "
         "--diffuse 0.7 --effects phong,shadows,depth_cue --specular 0.6 --shininess 12 "
         "--depth-cue-start 30 --depth-cue-end 60 --depth-cue-strength 0.5 "
         "--depth-cue-color 0.3,0.3,0.3 --background 0.1,0.2,0.3 --method linear --view shaded "
         "--no-macrocells --shadow-bias 0.1"},
        {"transparent",
         R"({"surfaces": [{"isovalue": 0.1, "color": [0.2, 0.6, 0.9], "opacity": 0.4},
                          {"isovalue": 0.6, "opacity": 0.7}],
             "surface_early_termination": 0.95, "samples_per_pixel": 4,
             "effects": ["phong", "shadows"], "image": {"width": 32, "height": 24}})",
         "--isovalue 0.1,0.6 --color 0.2,0.6,0.9 --opacity 0.4,0.7 "
         "--surface-early-termination 0.95 --samples-per-pixel 4 --effects phong,shadows "
         "--width 32 --height 24"},
        {"mip",
         R"({"mode": "mip", "mip": {"window": [0.1, 0.9], "color": [1, 0.5, 0.2]},
             "camera": {"projection": "orthographic", "height": 30},
             "image": {"width": 32, "height": 24}})",
         "--mode mip --mip-window 0.1,0.9 --mip-color 1,0.5,0.2 --projection orthographic "
         "--camera-height 30 --width 32 --height 24"},
        {"dvr",
         R"({"mode": "dvr", "dvr": {"window": [0.05, 0.95], "step": 0.7, "unit_distance": 2,
                                    "early_termination": 0.95, "shading": true,
                                    "method": "preintegrated"},
             "transfer_function": {"colormap": "viridis"},
             "image": {"width": 32, "height": 24}})",
         "--mode dvr --dvr-window 0.05,0.95 --dvr-step 0.7 --dvr-unit-distance 2 "
         "--early-termination 0.95 --dvr-shading --dvr-method preintegrated "
         "--transfer-function viridis --width 32 --height 24"},
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(c.name);
        std::string scene = c.scene;
        scene.insert(1, R"("dataset": ")" + ball() + "\", ");
        writeFile(dir_.file("s.json"), scene);
        const std::string fromScene = dir_.file(std::string(c.name) + "_scene.png");
        const std::string fromOptions = dir_.file(std::string(c.name) + "_options.png");
        const RunResult a = render(dir_.file("s.json") + " -o " + fromScene);
        ASSERT_EQ(a.status, 0) << a.err;
        const RunResult b = render(ball() + " -o " + fromOptions + " " + c.options);
        ASSERT_EQ(b.status, 0) << b.err;
        EXPECT_EQ(readFile(fromOptions), readFile(fromScene));
        EXPECT_GT(readFile(fromScene).size(), 100u);
        // Options over the scene win: a different background is a different image.
        const RunResult o = render(dir_.file("s.json") + " -o " + dir_.file("o.png") +
                                   " --background 1,1,1");
        ASSERT_EQ(o.status, 0) << o.err;
        EXPECT_NE(readFile(dir_.file("o.png")), readFile(fromScene));
    }
}

TEST_F(RenderDefaults, AFileThatIsNotABrickedDatasetGetsTheHint) {
    const std::string raw = dir_.file("scan.raw");
    writeFile(raw, std::string(4096, '\x10'));
    writeFile(dir_.file("s.json"), R"({"dataset": "scan.raw", "isovalue": 1})");
    for (const std::string& args :
         {"render " + raw + " -o " + dir_.file("x.png"),
          "render --dataset " + raw + " -o " + dir_.file("x.png"),
          "render " + dir_.file("s.json") + " -o " + dir_.file("x.png"), "info " + raw,
          "view " + raw}) {
        SCOPED_TRACE(args);
        const RunResult r = runVmdsm(dir_, args);
        EXPECT_EQ(r.status, 1);
        EXPECT_NE(r.err.find("scan.raw: not a bricked dataset"), std::string::npos) << r.err;
        EXPECT_NE(r.err.find("run vmdsm brick first: vmdsm brick "), std::string::npos) << r.err;
        EXPECT_FALSE(fs::exists(dir_.file("x.png")));
    }
    const RunResult none = render("-o " + dir_.file("x.png"));
    EXPECT_EQ(none.status, 1);
    EXPECT_NE(none.err.find("nothing to render"), std::string::npos) << none.err;
    const RunResult missing = render(dir_.file("gone.vmdsm") + " -o " + dir_.file("x.png"));
    EXPECT_EQ(missing.status, 1);
    EXPECT_NE(missing.err.find("gone.vmdsm: cannot open: No such file"), std::string::npos)
        << missing.err;
}

}  // namespace
}  // namespace vmdsm
