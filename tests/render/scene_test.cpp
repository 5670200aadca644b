// The scene file: a full example parses; every kind of bad input is an error naming the file
// and the field.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "render/scene.h"
#include "render/view_json.h"

namespace vmdsm::render {
namespace {

const char* kExample = R"({
  "description": "bonsai, two surfaces",
  "dataset": "bonsai.vmdsm",
  "mode": "isosurface",
  "surfaces": [{"isovalue": 40, "color": [0.9, 0.8, 0.6]}, {"isovalue": 90}],
  "camera": {"projection": "perspective", "eye": [400, -300, 300], "target": [128, 128, 128],
             "up": [0, 0, 1], "fov": 35},
  "image": {"width": 640, "height": 480, "tile": 16},
  "lights": [{"type": "directional", "direction": [-1, 1, -1], "color": [1, 1, 1], "intensity": 0.9},
             {"type": "point", "position": [0, 0, 500], "intensity": 0.3}],
  "ambient": 0.1, "diffuse": 0.9,
  "effects": ["lambertian", "phong", "shadows", "depth_cue"],
  "phong": {"specular": 0.5, "shininess": 40},
  "depth_cue": {"start": 200, "end": 800, "strength": 0.6, "color": [0, 0, 0]},
  "background": [0.05, 0.05, 0.08],
  "method": "neubauer:3",
  "view": "tiles+bricks",
  "macrocells": true,
  "shadow_bias": 0.1
})";

TEST(Scene, PacketsSwitch) {
    auto off = parseScene(std::string(R"({"isovalue": 1})"), "");
    auto on = parseScene(std::string(R"({"isovalue": 1, "packets": true})"), "");
    ASSERT_TRUE(off.ok() && on.ok());
    EXPECT_FALSE(off->frame.packets);
    EXPECT_TRUE(on->frame.packets);
}

TEST(Scene, ParsesTheDocumentedExample) {
    auto s = parseScene(std::string(kExample), "/data/scenes/bonsai.json");
    ASSERT_TRUE(s.ok()) << s.message();
    EXPECT_EQ(s->dataset, "/data/scenes/bonsai.vmdsm");  // relative to the scene file
    const FrameSpec& f = s->frame;
    ASSERT_EQ(f.surfaces.size(), 2u);
    EXPECT_EQ(f.surfaces[0].isovalue, 40);
    EXPECT_EQ(f.surfaces[0].color, Vec3(0.9, 0.8, 0.6));
    EXPECT_EQ(f.surfaces[1].color, defaultSurfaceColor(1));
    EXPECT_EQ(f.camera.eye, Vec3(400, -300, 300));
    EXPECT_EQ(f.camera.fovDeg, 35);
    EXPECT_TRUE(s->hasEye && s->hasTarget && s->hasUp);
    EXPECT_EQ(f.width, 640);
    EXPECT_EQ(f.height, 480);
    ASSERT_EQ(f.lights.size(), 2u);
    EXPECT_EQ(f.lights[1].type, LightType::kPoint);
    EXPECT_EQ(f.effects, effect::kPhong | effect::kShadows | effect::kDepthCue);
    EXPECT_EQ(f.phong.shininess, 40);
    EXPECT_FALSE(f.depthCue.useBackground);
    EXPECT_EQ(f.method, Method::neubauer(3));
    EXPECT_EQ(f.view, View::kTilesBricks);
    EXPECT_EQ(f.shadowBias, 0.1);
    EXPECT_EQ(s->isoFields[1], "surfaces[1].isovalue");
}

TEST(Scene, ShorthandIsovalueAndMip) {
    auto s = parseScene(std::string(R"({"dataset": "/x.vmdsm", "isovalue": 12.5})"), "s.json");
    ASSERT_TRUE(s.ok()) << s.message();
    ASSERT_EQ(s->frame.surfaces.size(), 1u);
    EXPECT_EQ(s->frame.surfaces[0].isovalue, 12.5);
    EXPECT_EQ(s->isoFields[0], "isovalue");
    EXPECT_FALSE(s->hasEye);
    auto m = parseScene(std::string(R"({"dataset": "x", "mode": "mip", "mip": {"window": [0, 80]}})"), "");
    ASSERT_TRUE(m.ok()) << m.message();
    EXPECT_EQ(m->frame.mode, Mode::kMip);
    EXPECT_EQ(m->frame.mip.hi, 80);
}

void expectError(const std::string& text, const std::string& expected) {
    auto s = parseScene(text, "scene.json");
    ASSERT_FALSE(s.ok()) << text;
    EXPECT_EQ(s.message().rfind("scene.json: ", 0), 0u) << s.message();
    EXPECT_NE(s.message().find(expected), std::string::npos)
        << "expected \"" << expected << "\" in: " << s.message();
}

// "fovy" as session files and the viewer write it (render/view_json.h); "fov", the scene files'
// spelling before, still reads; none is the one default.
TEST(Scene, CameraFovyTheOldFovAndTheDefault) {
    for (const char* key : {"fovy", "fov"}) {
        auto s = parseScene(std::string(R"({"isovalue": 1, "camera": {")") + key + R"(": 30}})", "");
        ASSERT_TRUE(s.ok()) << key << ": " << s.message();
        EXPECT_EQ(s->frame.camera.fovDeg, 30) << key;
    }
    auto d = parseScene(std::string(R"({"isovalue": 1, "camera": {"eye": [1, 2, 3]}})"), "");
    ASSERT_TRUE(d.ok()) << d.message();
    EXPECT_EQ(d->frame.camera.fovDeg, kDefaultFovY);
    expectError(R"({"isovalue": 1, "camera": {"fov": 30, "fovy": 30}})",
                "camera.fov: the old spelling of \"fovy\"");
    expectError(R"({"isovalue": 1, "camera": {"fovy": 180}})", "camera.fovy: 180 degrees");
    // The viewer's effects object reads as the list.
    auto e = parseScene(
        std::string(R"({"isovalue": 1, "effects": {"phong": true, "shadows": false, "depth_cue": true}})"), "");
    ASSERT_TRUE(e.ok()) << e.message();
    EXPECT_EQ(e->frame.effects, effect::kPhong | effect::kDepthCue);
}

TEST(Scene, BadInputNamesTheField) {
    expectError(R"({"isovalue": 1, "colour": [1,1,1]})", "colour: unknown field");
    expectError(R"({"isovalue": 1, "camera": {"fvoy": 30}})", "camera: unknown field \"fvoy\"");
    expectError(R"({"surfaces": [{"isovalue": 1, "alpha": 0.5}]})", "surfaces[0].alpha: unknown field");
    expectError(R"({"surfaces": [{"isovalue": 1, "opacity": 1.5}]})",
                "surfaces[0].opacity: 1.5 must be in [0, 1]");
    expectError(R"({"isovalue": 1, "lights": [{"type": "spot", "direction": [0,0,1]}]})",
                "lights[0].type: unknown light type \"spot\"");
    expectError(R"({"isovalue": 1, "lights": [{"type": "point"}]})", "lights[0].position: missing");
    expectError(R"({"isovalue": 1, "effects": ["phong", "fog"]})", "effects[1]: unknown effect \"fog\"");
    expectError(R"({"isovalue": 1, "effects": ["mip"]})", "effects[0]: \"mip\" is a mode");
    expectError(R"({"isovalue": 1, "effects": "phong"})", "effects: must be an array");
    expectError(R"({"isovalue": "forty"})", "isovalue: must be a number");
    expectError(R"({"isovalue": 1, "surfaces": []})", "isovalue: give either");
    expectError(R"({"dataset": "x"})", "isovalue: missing");
    // A number beyond double's range is nlohmann's out_of_range, not a parse_error (found by
    // fuzzing: it escaped as an exception).
    expectError(R"({"isovalue": 1e400})", "not valid JSON");
    expectError(R"({"surfaces": [{"color": [1,0,0]}]})", "surfaces[0].isovalue: missing");
    expectError(R"({"isovalue": 1, "camera": {"eye": [1, 2]}})", "camera.eye: must be an array of 3");
    expectError(R"({"isovalue": 1, "camera": {"projection": "fisheye"}})", "camera.projection");
    expectError(R"({"isovalue": 1, "image": {"width": 12.5}})", "image.width: must be an integer");
    expectError(R"({"isovalue": 1, "method": "cardano"})", "method: unknown method \"cardano\"");
    expectError(R"({"isovalue": 1, "method": "sampled:0"})", "method: sampled:0");
    expectError(R"({"isovalue": 1, "view": "wireframe"})", "view: unknown view");
    expectError(R"({"isovalue": 1, "mode": "volume"})", "mode: unknown mode \"volume\" (known: isosurface, mip, dvr)");
    expectError(R"({"isovalue": 1, "macrocells": 1})", "macrocells: must be true or false");
    expectError(R"({"isovalue": 1, "packets": "on"})", "packets: must be true or false");
    expectError(R"({"mode": "mip", "mip": {"window": [5, 5]}})", "mip.window");
    expectError(R"({"isovalue": 1, "phong": {"exponent": 3}})", "phong.exponent: unknown field");
    expectError(R"({"isovalue": 1,})", "not valid JSON");
    expectError(R"([1, 2])", "must be an object");
}

TEST(Scene, HelpTextNamesEveryKeyTheParserKnows) {
    // The parser's own list of known keys (from its unknown-field error) against the --help text.
    auto bad = parseScene(std::string(R"({"isovalue": 1, "no_such_key": 1})"), "s.json");
    ASSERT_FALSE(bad.ok());
    const std::string msg = bad.message();
    const size_t open = msg.find("(known: ");
    ASSERT_NE(open, std::string::npos) << msg;
    std::string list = msg.substr(open + 8, msg.rfind(')') - open - 8);
    const std::string help = sceneFileHelp();
    int keys = 0;
    for (size_t pos = 0; pos <= list.size();) {
        const size_t comma = std::min(list.find(", ", pos), list.size());
        const std::string key = list.substr(pos, comma - pos);
        pos = comma + 2;
        if (key == "description") continue;  // free text, not worth a help line
        ++keys;
        EXPECT_NE(help.find(key), std::string::npos) << "--help does not mention " << key;
    }
    EXPECT_GE(keys, 18);
    for (const char* name : {"exact", "neubauer:K", "sampled:DT", "tiles+bricks", "depth_cue", "mip"})
        EXPECT_NE(help.find(name), std::string::npos) << name;
}

TEST(Scene, BindChecksTheIsovalueAgainstTheDataRangeAndFillsTheCamera) {
    volume::VolumeHeader h;
    h.dims = {256, 256, 128};
    h.spacing = {1, 1, 2};
    h.valueMin = 0;
    h.valueMax = 255;
    auto s = parseScene(std::string(R"({"dataset": "b.vmdsm", "surfaces": [{"isovalue": 40}, {"isovalue": 300}]})"),
                        "scene.json");
    ASSERT_TRUE(s.ok());
    Status st = bindScene(*s, h);
    ASSERT_FALSE(st.ok());
    EXPECT_NE(st.message().find("scene.json: surfaces[1].isovalue: 300 is outside the data range [0, 255]"),
              std::string::npos)
        << st.message();
    s->frame.surfaces[1].isovalue = 255;  // the ends of the range are allowed
    ASSERT_TRUE(bindScene(*s, h).ok());
    EXPECT_EQ(s->frame.camera.target, Vec3(127.5, 127.5, 127));
    const Vec3 v = s->frame.camera.eye - s->frame.camera.target;
    EXPECT_GT(std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z), 200.0);  // outside the volume
    // The isovalue of a MIP scene is not checked.
    auto m = parseScene(std::string(R"({"dataset": "b", "mode": "mip", "isovalue": 900})"), "m.json");
    ASSERT_TRUE(m.ok());
    EXPECT_TRUE(bindScene(*m, h).ok());
}

}  // namespace
}  // namespace vmdsm::render
