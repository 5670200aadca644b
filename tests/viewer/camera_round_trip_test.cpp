// One camera and effects codec for scene files, session files and the viewer (render/view_json.h):
// a camera copied from a recording (a session file, a viewer state, the page's recording) works
// in a scene file and gives the very same camera, and back; the old spellings ("fov",
// "highlights", "depthCue") are read everywhere; the default field of view is the same in all
// three.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "cluster/session.h"
#include "render/scene.h"
#include "render/view_json.h"
#include "viewer/frame_source.h"
#include "viewer/view_state.h"

namespace vmdsm::viewer {
namespace {

using nlohmann::json;

// A scene of one isosurface with `camera` (and `effects`, if given), parsed.
render::Scene sceneWith(const json& camera, const json& effects = nullptr) {
    json j = {{"isovalue", 1}, {"camera", camera}};
    if (!effects.is_null()) j["effects"] = effects;
    auto s = render::parseScene(j, "");
    EXPECT_TRUE(s.ok()) << s.message() << "\n" << j.dump();
    return s.ok() ? *s : render::Scene{};
}

void expectSameCamera(const render::CameraSpec& a, const render::CameraSpec& b) {
    EXPECT_EQ(a.eye, b.eye);
    EXPECT_EQ(a.target, b.target);
    EXPECT_EQ(a.up, b.up);
    EXPECT_EQ(a.fovDeg, b.fovDeg);
    EXPECT_EQ(a.projection, b.projection);
}

ViewLimits wide() {
    ViewLimits l;
    l.valueMin = 0;
    l.valueMax = 255;
    return l;
}

TEST(CameraRoundTrip, AViewerCameraWorksInASceneFile) {
    Camera c;
    c.eye = {100.25, -50.5, 20.125};
    c.target = {31.5, 31.5, 31.5};
    c.up = {0.1, 0.2, 0.97};
    c.fovY = 33.3;
    const render::Scene s = sceneWith(toJson(c));
    EXPECT_TRUE(s.hasEye && s.hasTarget && s.hasUp);
    expectSameCamera(s.frame.camera, toCameraSpec(c));
    // And back: the scene's camera, written by the codec, is a valid viewer camera.
    auto back = parseCamera(render::cameraToJson(s.frame.camera), wide());
    ASSERT_TRUE(back.ok()) << back.message();
    EXPECT_EQ(*back, c);
}

TEST(CameraRoundTrip, ASessionFramesCameraWorksInASceneFileAndBack) {
    cluster::SessionFrame f;
    f.camera.eye = render::Vec3(150, -95, 110);
    f.camera.target = render::Vec3(31.5, 31.5, 31.5);
    f.camera.up = render::Vec3(0, 0, 1);
    f.camera.fovDeg = 38;
    f.isovalue = 120;
    const json frame = cluster::frameToJson(f);
    const render::Scene s = sceneWith(frame["camera"]);
    expectSameCamera(s.frame.camera, f.camera);
    // A scene file's camera as a session frame.
    const json sceneCamera = {{"eye", {1, 2, 3}}, {"target", {4, 5, 6}}, {"fovy", 22}};
    auto session = cluster::parseSession(json{{"camera", sceneCamera}, {"isovalue", 7}}.dump(),
                                         "s.jsonl");
    ASSERT_TRUE(session.ok()) << session.message();
    expectSameCamera(session->frames[0].camera, sceneWith(sceneCamera).frame.camera);
}

TEST(CameraRoundTrip, ThePagesRecordingWorksInASceneFile) {
    const std::string path =
        std::string(VMDSM_SOURCE_DIR) + "/tests/viewer/data/recorded_session.json";
    std::ifstream in(path);
    ASSERT_TRUE(in) << path;
    std::stringstream text;
    text << in.rdbuf();
    const json doc = json::parse(text.str());
    auto session = cluster::parseSession(text.str(), "recorded_session.json");
    ASSERT_TRUE(session.ok()) << session.message();
    for (size_t i = 0; i < session->frames.size(); ++i) {
        SCOPED_TRACE(i);
        const json& frame = doc["frames"][i];
        const render::Scene s = sceneWith(frame["camera"], frame["effects"]);
        expectSameCamera(s.frame.camera, session->frames[i].camera);
        // Its effects use the viewer's old spellings, which a scene reads too.
        EXPECT_EQ(s.frame.effects, frame["effects"]["shadows"].get<bool>()
                                       ? render::effect::kShadows
                                       : render::effect::kNone);
    }
}

TEST(CameraRoundTrip, TheOldSpellingsAreReadEverywhereAndNeverWritten) {
    const json old = {{"eye", {10, 0, 0}}, {"target", {0, 0, 0}}, {"up", {0, 0, 1}}, {"fov", 30}};
    EXPECT_EQ(sceneWith(old).frame.camera.fovDeg, 30);
    auto session = cluster::parseSession(json{{"camera", old}, {"isovalue", 1}}.dump(), "s");
    ASSERT_TRUE(session.ok()) << session.message();
    EXPECT_EQ(session->frames[0].camera.fovDeg, 30);
    auto viewerCamera = parseCamera(old, wide());
    ASSERT_TRUE(viewerCamera.ok()) << viewerCamera.message();
    EXPECT_EQ(viewerCamera->fovY, 30);
    EXPECT_EQ(toJson(*viewerCamera).dump(), R"({"eye":[10.0,0.0,0.0],"fovy":30.0,"target":[0.0,0.0,0.0],"up":[0.0,0.0,1.0]})");

    // Both spellings at once is an error naming the old one.
    json both = old;
    both["fovy"] = 31;
    auto e = render::parseScene(json{{"isovalue", 1}, {"camera", both}}, "scene.json");
    ASSERT_FALSE(e.ok());
    EXPECT_NE(e.message().find("scene.json: camera.fov: the old spelling of \"fovy\""),
              std::string::npos)
        << e.message();

    // The viewer's old effect names, in a viewer state and in a scene.
    Effects fx;
    fx.highlights = true;
    fx.depthCue = true;
    EXPECT_EQ(toJson(fx).dump(), R"({"depth_cue":true,"phong":true,"shadows":false})");
    const json oldFx = {{"shadows", false}, {"highlights", true}, {"depthCue", true}};
    auto mask = render::readEffects(oldFx, "effects", true);
    ASSERT_TRUE(mask.ok()) << mask.message();
    EXPECT_EQ(*mask, toEffectMask(fx));
    EXPECT_EQ(sceneWith(old, oldFx).frame.effects, toEffectMask(fx));
    EXPECT_EQ(sceneWith(old, toJson(fx)).frame.effects, toEffectMask(fx));
    EXPECT_EQ(sceneWith(old, json{"phong", "depth_cue"}).frame.effects, toEffectMask(fx));
}

TEST(CameraRoundTrip, OneDefaultFieldOfView) {
    EXPECT_EQ(render::kDefaultFovY, 40);
    EXPECT_EQ(render::CameraSpec{}.fovDeg, render::kDefaultFovY);
    EXPECT_EQ(Camera{}.fovY, render::kDefaultFovY);
    EXPECT_EQ(cluster::SessionFrame{}.camera.fovDeg, render::kDefaultFovY);
    EXPECT_EQ(sceneWith(json{{"eye", {10, 0, 0}}}).frame.camera.fovDeg, render::kDefaultFovY);
    DataInfo info;
    info.dims = {32, 32, 32};
    Histogram h;
    EXPECT_EQ(defaultView(info, h, 64, 64).camera.fovY, render::kDefaultFovY);
    for (const auto& f : cluster::builtinFig9(cluster::SessionVolume{}).frames)
        ASSERT_EQ(f.camera.fovDeg, render::kDefaultFovY);
}

}  // namespace
}  // namespace vmdsm::viewer
