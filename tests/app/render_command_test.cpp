// `vmdsm render` end to end, run as a user would: a scene file over a small generated
// sphere; PNG and EXR with depth and normal channels; the diagnostic views; the counters prove
// that a disabled effect costs nothing; the same image for any thread count; every bad-input case
// exits with status 1, prints one error naming the field and writes no image;
// --help describes the scene file.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "testutil/files.h"
#include "testutil/programs.h"

namespace vmdsm {
namespace {

namespace fs = std::filesystem;

using namespace vmdsm::testutil;  // TempDir, readFile, runVmdsm, ... (tests/testutil)

// The counters vmdsm render prints, one "  name value" per line.
std::map<std::string, unsigned long long> counters(const std::string& out) {
    std::map<std::string, unsigned long long> m;
    std::istringstream in(out);
    std::string line;
    while (std::getline(in, line)) {
        if (line.rfind("  ", 0) != 0) continue;
        std::istringstream l(line);
        std::string name;
        unsigned long long v = 0;
        if (l >> name >> v) m[name] = v;
    }
    return m;
}

// Channel names of an OpenEXR file's header (the "channels" chlist attribute).
std::vector<std::string> exrChannels(const std::string& bytes) {
    std::vector<std::string> names;
    if (bytes.size() < 8 || bytes.compare(0, 4, "\x76\x2f\x31\x01") != 0) return names;
    const std::string key("channels\0chlist\0", 16);
    size_t i = bytes.find(key);
    if (i == std::string::npos) return names;
    i += key.size();
    uint32_t size = 0;
    for (int b = 3; b >= 0; --b) size = size << 8 | uint8_t(bytes[i + size_t(b)]);
    size_t j = i + 4;
    const size_t end = j + size - 1;  // the list ends with a NUL
    while (j < end && j < bytes.size()) {
        const size_t z = bytes.find('\0', j);
        if (z == std::string::npos) break;
        names.push_back(bytes.substr(j, z - j));
        j = z + 1 + 16;  // pixel type, pLinear + reserved, xSampling, ySampling
    }
    return names;
}

// One small volume and scene for the whole suite (each vmdsm start costs ~0.3 s of CPU here, so
// the cases are few and chosen to cover each item once).
class RenderCommand : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        shared_ = new TempDir();
        const RunResult g = runVmdsm(*shared_, "gen sphere --size 24 --type float32 --radius 7 --quiet -o " +
                                                shared_->file("sphere.vmdsm"));
        ASSERT_EQ(g.status, 0) << g.err;
        writeFile(shared_->file("scene.json"),
                  R"({"dataset": "sphere.vmdsm", "isovalue": 0,
                      "image": {"width": 64, "height": 48, "tile": 8},
                      "lights": [{"type": "directional", "direction": [-1, 1, -1]}]})");
    }
    static void TearDownTestSuite() {
        delete shared_;
        shared_ = nullptr;
    }
    RunResult render(const std::string& args) {
        return runVmdsm(dir_, std::string("render ") + scene() + " " + args);
    }
    static std::string scene() { return shared_->file("scene.json"); }

    static TempDir* shared_;
    TempDir dir_;  // this test's outputs
};
TempDir* RenderCommand::shared_ = nullptr;

TEST_F(RenderCommand, WritesPngAndExrWithDepthAndNormalChannels) {
    const std::string png = dir_.file("out.png");
    const RunResult r = render(std::string("-o ") + png + " --exr");
    ASSERT_EQ(r.status, 0) << r.err;
    const std::string bytes = readFile(png);
    ASSERT_GT(bytes.size(), 24u);
    EXPECT_EQ(bytes.compare(0, 8, "\x89PNG\r\n\x1a\n"), 0);
    auto be32 = [&](size_t at) {
        uint32_t v = 0;
        for (size_t k = 0; k < 4; ++k) v = v << 8 | uint8_t(bytes[at + k]);
        return v;
    };
    EXPECT_EQ(be32(16), 64u);  // IHDR width, height
    EXPECT_EQ(be32(20), 48u);
    const std::vector<std::string> ch = exrChannels(readFile(dir_.file("out.exr")));
    for (const char* want : {"R", "G", "B", "Z", "N.X", "N.Y", "N.Z", "mask"})
        EXPECT_NE(std::find(ch.begin(), ch.end(), want), ch.end()) << "no EXR channel " << want;
    auto c = counters(r.out);
    EXPECT_EQ(c["primary_rays"], 64u * 48u);
    EXPECT_GT(c["hits"], 100u);
    EXPECT_LT(c["hits"], 64u * 48u);
    // -o x.exr alone writes an EXR too (RGB).
    const RunResult e = render(std::string("-o ") + dir_.file("only.exr"));
    ASSERT_EQ(e.status, 0) << e.err;
    const std::vector<std::string> rgb = exrChannels(readFile(dir_.file("only.exr")));
    EXPECT_NE(std::find(rgb.begin(), rgb.end(), "R"), rgb.end());
}

TEST_F(RenderCommand, DisabledEffectsCostNothingAndViewsRender) {
    std::map<std::string, std::map<std::string, unsigned long long>> c;
    const std::string shaded = dir_.file("shaded.png");
    for (const char* e : {"none", "phong,depth_cue", "shadows", "mip"}) {
        const std::string out = std::string(e) == "none" ? shaded : dir_.file("e.png");
        const RunResult r = render("-o " + out + " --effects " + e + " --threads 2");
        ASSERT_EQ(r.status, 0) << e << ": " << r.err;
        c[e] = counters(r.out);
    }
    for (const char* e : {"none", "phong,depth_cue", "mip"}) EXPECT_EQ(c[e]["shadow_rays"], 0u) << e;
    EXPECT_GT(c["shadows"]["shadow_rays"], 0u);
    // Phong and depth cueing change colours only: not one more cell or voxel read.
    EXPECT_EQ(c["phong,depth_cue"]["cells_visited"], c["none"]["cells_visited"]);
    EXPECT_EQ(c["phong,depth_cue"]["voxel_reads"], c["none"]["voxel_reads"]);
    EXPECT_GT(c["shadows"]["voxel_reads"], c["none"]["voxel_reads"]);

    for (const char* v : {"tiles+bricks", "normal"}) {
        const std::string out = dir_.file(std::string("view_") + v + ".png");
        const RunResult r = render(std::string("-o ") + out + " --view " + v);
        ASSERT_EQ(r.status, 0) << v << ": " << r.err;
        EXPECT_NE(readFile(out), readFile(shaded)) << v;
    }
}

TEST_F(RenderCommand, SameImageForAnyThreadCount) {
    for (const char* args : {"--effects phong,shadows --method sampled:0.5", "--effects mip"}) {
        SCOPED_TRACE(args);
        std::string first;
        for (int t : {1, 3}) {
            const std::string out = dir_.file(std::string("t") + std::to_string(t) + ".png");
            const RunResult r = render(std::string("-o ") + out + " --threads " + std::to_string(t) + " " + args);
            ASSERT_EQ(r.status, 0) << r.err;
            if (first.empty()) first = readFile(out);
            else EXPECT_EQ(readFile(out), first) << t << " threads";
        }
    }
}

TEST_F(RenderCommand, BadInputNamesTheFieldAndExitsWithStatus1) {
    struct Case {
        std::string scene;  // "" = the good scene
        std::string args, message;
    };
    // Bad scene input, one case each (the parser's other cases: tests/render/scene_test.cpp).
    const Case cases[] = {
        {R"({"dataset": "missing.vmdsm", "isovalue": 0})", "", "dataset: "},
        {R"({"isovalue": 0})", "", "dataset: missing"},
        {R"({"dataset": "sphere.vmdsm", "surfaces": [{"isovalue": 0}, {"isovalue": -1e9}]})", "",
         "surfaces[1].isovalue: -1e+09 is outside the data range"},
        {R"({"dataset": "sphere.vmdsm", "isovalue": 0, "camera": {"eye": [0, 0, 90], "target": [0, 0, 0]}})",
         "", "camera.up: parallel to the view direction"},
        {R"({"dataset": "sphere.vmdsm", "isovalue": 0, "effects": ["phong", "fog"]})", "",
         "effects[1]: unknown effect \"fog\""},
        {R"({"dataset": "sphere.vmdsm", "isovalue": 0, "camera": {"fvoy": 30}})", "", "camera: unknown field \"fvoy\""},
        {"", "--isovalue 1e9", "--isovalue[0]: 1e+09 is outside the data range"},
        {"", "--effects fog", "--effects: unknown effect \"fog\""},
    };
    // The bad scene sits beside the dataset, so "dataset": "sphere.vmdsm" resolves.
    const std::string bad = shared_->file("bad.json");
    for (const Case& c : cases) {
        SCOPED_TRACE(c.scene + " " + c.args);
        const std::string out = dir_.file("bad.png");
        std::error_code ec;
        fs::remove(out, ec);
        std::string scene = RenderCommand::scene();
        if (!c.scene.empty()) {
            writeFile(bad, c.scene);
            scene = bad;
        }
        const RunResult r = runVmdsm(dir_, std::string("render ") + scene + " -o " + out + " " + c.args);
        EXPECT_EQ(r.status, 1);
        EXPECT_NE(r.err.find("vmdsm render: error: "), std::string::npos) << r.err;
        EXPECT_NE(r.err.find(c.message), std::string::npos) << r.err;
        EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;  // one line
        EXPECT_FALSE(fs::exists(out));
    }
    const RunResult none = runVmdsm(dir_, std::string("render ") + dir_.file("nope.json") + " -o " + dir_.file("x.png"));
    EXPECT_EQ(none.status, 1);
    EXPECT_NE(none.err.find("nope.json: cannot open scene file"), std::string::npos) << none.err;
}

TEST_F(RenderCommand, HelpDescribesTheSceneFileAndTheOutput) {
    const RunResult r = runVmdsm(dir_, "render --help");
    ASSERT_EQ(r.status, 0) << r.err;
    for (const char* want : {"SCENE", "--output", "--method", "--view", "--effects", "--exr",
                             "Scene file", "isovalue", "surfaces", "camera", "effects", "shadows",
                             "Z (hit distance", "Examples:", "docs/renderer.md"})
        EXPECT_NE(r.out.find(want), std::string::npos) << "--help lacks " << want;
}

}  // namespace
}  // namespace vmdsm
