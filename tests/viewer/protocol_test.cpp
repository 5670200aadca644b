#include <gtest/gtest.h>

#include <cmath>

#include "render/scene.h"
#include "render/transfer_function.h"
#include "viewer/protocol.h"
#include "viewer/scene_export.h"
#include "viewer/tile_renderer_source.h"

namespace vmdsm::viewer {
namespace {

ViewLimits limits() {
    ViewLimits l;
    l.valueMin = 0;
    l.valueMax = 255;
    l.timesteps = 3;
    l.maxWidth = 800;
    l.maxHeight = 600;
    l.maxCoordinate = 1e6;
    return l;
}

nlohmann::json validView() {
    return nlohmann::json::parse(R"({
        "type": "view", "seq": 7, "interacting": true,
        "camera": {"eye": [100, 50, 20], "target": [32, 32, 32], "up": [0, 0, 1], "fovy": 35},
        "isovalue": 128.5, "timestep": 2, "mode": "mip",
        "surfaces": [{"isovalue": 60, "color": [0.2, 0.5, 0.9]}],
        "effects": {"shadows": true, "highlights": false, "depthCue": true},
        "transfer_function": {"colormap": "viridis", "opacity": [[0, 0], [0.4, 0.1], [1, 0.8]]},
        "dvr": {"window": [10, 200], "step": 0.75, "method": "preintegrated", "shading": true},
        "mip": {"window": [20, 250]},
        "diagnostic": "bricks", "width": 640, "height": 480})");
}

// The error for `j`, or "" if it was accepted.
std::string errorOf(const std::string& text) {
    auto r = parseClientMessage(text, limits());
    if (auto* e = std::get_if<ProtocolError>(&r)) return e->message;
    return "";
}
std::string errorOf(const char* text) { return errorOf(std::string(text)); }
std::string errorOf(const nlohmann::json& j) { return errorOf(j.dump()); }

TEST(Protocol, ParsesAValidViewMessage) {
    auto r = parseClientMessage(validView().dump(), limits());
    ASSERT_TRUE(std::holds_alternative<ClientMessage>(r)) << std::get<ProtocolError>(r).message;
    const auto& m = std::get<ViewRequest>(std::get<ClientMessage>(r));
    EXPECT_EQ(m.seq, 7u);
    EXPECT_TRUE(m.interacting);
    EXPECT_EQ(m.view.camera.eye, (Vec3{100, 50, 20}));
    EXPECT_EQ(m.view.camera.fovY, 35);
    EXPECT_EQ(m.view.isovalue, 128.5);
    EXPECT_EQ(m.view.timestep, 2);
    EXPECT_EQ(m.view.mode, RenderMode::kMip);
    EXPECT_TRUE(m.view.effects.shadows);
    EXPECT_FALSE(m.view.effects.highlights);
    EXPECT_TRUE(m.view.effects.depthCue);
    EXPECT_EQ(m.view.diagnostic, DiagnosticView::kBricks);
    EXPECT_EQ(m.view.width, 640u);
    EXPECT_EQ(m.view.height, 480u);
    EXPECT_EQ(m.view.scale, 1.0);
}

TEST(Protocol, RoundTripsThroughToJson) {
    auto r = parseClientMessage(validView().dump(), limits());
    const auto v = std::get<ViewRequest>(std::get<ClientMessage>(r)).view;
    nlohmann::json j = toJson(v);
    j["type"] = "view";
    j["seq"] = 1;
    j["interacting"] = false;
    auto r2 = parseClientMessage(j.dump(), limits());
    ASSERT_TRUE(std::holds_alternative<ClientMessage>(r2));
    EXPECT_EQ(std::get<ViewRequest>(std::get<ClientMessage>(r2)).view, v);
}

TEST(Protocol, RejectsMalformedMessages) {
    EXPECT_NE(errorOf("not json"), "");
    EXPECT_NE(errorOf(""), "");
    EXPECT_NE(errorOf("[1,2,3]"), "");
    EXPECT_NE(errorOf("42"), "");
    EXPECT_NE(errorOf(R"({"type": "view"})"), "");                       // no seq
    EXPECT_NE(errorOf(R"({"seq": 1})"), "");                              // no type
    EXPECT_NE(errorOf(R"({"type": 3, "seq": 1})"), "");
    EXPECT_NE(errorOf(R"({"type": "launch", "seq": 1})").find("unknown message type"), std::string::npos);
    EXPECT_NE(errorOf(R"({"type": "snapshot", "seq": -1})"), "");
    EXPECT_NE(errorOf(R"({"type": "snapshot", "seq": 1.5})"), "");
    EXPECT_NE(errorOf(R"({"type": "snapshot", "seq": 1e300})"), "");
    EXPECT_NE(errorOf(R"({"type": "snapshot", "seq": 1, "path": "/etc/passwd"})"), "");
    EXPECT_EQ(errorOf(R"({"type": "snapshot", "seq": 1})"), "");
}

TEST(Protocol, ErrorsKeepTheSequenceNumber) {
    auto j = validView();
    j["isovalue"] = 1000;
    auto r = parseClientMessage(j.dump(), limits());
    ASSERT_TRUE(std::holds_alternative<ProtocolError>(r));
    EXPECT_EQ(std::get<ProtocolError>(r).seq, std::optional<uint64_t>(7));
}

TEST(Protocol, RejectsOversizedAndDeeplyNestedInput) {
    auto j = validView();
    j["padding"] = std::string(kMaxMessageBytes, 'x');
    EXPECT_NE(errorOf(j).find("exceeds the limit"), std::string::npos);
    std::string deep = R"({"type":"view","seq":1,"x":)" + std::string(100, '[') + std::string(100, ']') + "}";
    EXPECT_NE(errorOf(deep).find("nests deeper"), std::string::npos);
    std::string veryDeep(kMaxMessageBytes, '[');
    EXPECT_NE(errorOf(veryDeep), "");
    // Brackets inside strings do not count.
    EXPECT_EQ(jsonNestingDepth(R"({"a": "[[[[[[[[[[[[", "b": "\"[["})"), 1);
    EXPECT_EQ(jsonNestingDepth(R"([[{"a": [1]}]])"), 4);
}

TEST(Protocol, NamesTheFieldOfAMissingOrUnknownField) {
    for (const char* f : {"camera", "isovalue", "surfaces", "timestep", "mode", "effects", "transfer_function",
                          "dvr", "mip", "diagnostic", "width", "height", "interacting"}) {
        auto j = validView();
        j.erase(f);
        EXPECT_NE(errorOf(j).find(f), std::string::npos) << f << ": " << errorOf(j);
    }
    auto j = validView();
    j["colour"] = "red";
    EXPECT_NE(errorOf(j).find("unknown field \"colour\""), std::string::npos);
    j = validView();
    j["camera"]["roll"] = 3;
    EXPECT_NE(errorOf(j).find("camera: unknown field"), std::string::npos);
    j = validView();
    j["effects"]["fog"] = true;
    EXPECT_NE(errorOf(j).find("effects: unknown field"), std::string::npos);
    j = validView();
    j["camera"].erase("up");
    EXPECT_NE(errorOf(j).find("camera.up"), std::string::npos);
    j = validView();
    j["effects"].erase("shadows");
    EXPECT_NE(errorOf(j).find("effects.shadows"), std::string::npos);
}

TEST(Protocol, RejectsNonFiniteAndWronglyTypedCameraValues) {
    // JSON has no NaN or Infinity; an overflowing literal is the way to smuggle one in.
    const std::string overflow =
        R"({"type":"view","seq":1,"interacting":false,"camera":{"eye":[1e999,0,0],)"
        R"("target":[0,0,0],"up":[0,0,1],"fovy":35},"isovalue":1,"timestep":0,"mode":"iso",)"
        R"("surfaces":[],"effects":{"shadows":false,"highlights":false,"depthCue":false},)"
        R"("transfer_function":{"colormap":"grayscale","opacity":[[0,0],[1,1]]},)"
        R"("dvr":{"window":[0,255],"step":0.5,"method":"sampled","shading":false},)"
        R"("mip":{"window":[0,255]},"diagnostic":"off","width":10,"height":10})";
    EXPECT_NE(errorOf(overflow), "");
    // The same message with a finite eye is accepted: the refusal above is the overflow's.
    std::string finite = overflow;
    finite.replace(finite.find("1e999"), 5, "100");
    EXPECT_EQ(errorOf(finite), "");
    EXPECT_NE(errorOf(R"({"type":"view","seq":1,"camera":{"eye":[NaN,0,0]}})"), "");
    for (auto bad : {nlohmann::json("1"), nlohmann::json(nullptr), nlohmann::json::array({1, 2}),
                     nlohmann::json::array({1, 2, 3, 4}), nlohmann::json::array({1, "2", 3}),
                     nlohmann::json::array({1e7, 0, 0})}) {
        auto j = validView();
        j["camera"]["eye"] = bad;
        EXPECT_NE(errorOf(j).find("camera.eye"), std::string::npos) << bad.dump() << ": " << errorOf(j);
    }
}

TEST(Protocol, RejectsDegenerateCameras) {
    auto j = validView();
    j["camera"]["target"] = j["camera"]["eye"];
    EXPECT_NE(errorOf(j).find("coincide"), std::string::npos);
    j = validView();
    j["camera"]["up"] = {0, 0, 0};
    EXPECT_NE(errorOf(j).find("zero"), std::string::npos);
    j = validView();
    j["camera"]["eye"] = {32, 32, 100};
    j["camera"]["up"] = {0, 0, 1};  // parallel to the viewing direction
    EXPECT_NE(errorOf(j).find("parallel"), std::string::npos);
    for (double fov : {0.0, 0.5, 170.5, 180.0, -35.0}) {
        j = validView();
        j["camera"]["fovy"] = fov;
        EXPECT_NE(errorOf(j).find("fovy"), std::string::npos) << fov;
    }
}

TEST(Protocol, IsovalueTimestepAndSizeMustBeInRange) {
    for (double iso : {0.0, 255.0, 17.25}) {
        auto j = validView();
        j["isovalue"] = iso;
        EXPECT_EQ(errorOf(j), "") << iso;
    }
    for (double iso : {-0.001, 255.001, 1e300}) {
        auto j = validView();
        j["isovalue"] = iso;
        EXPECT_NE(errorOf(j).find("isovalue"), std::string::npos) << iso;
    }
    auto j = validView();
    j["isovalue"] = "128";
    EXPECT_NE(errorOf(j).find("isovalue"), std::string::npos);
    for (auto ts : {nlohmann::json(-1), nlohmann::json(3), nlohmann::json(1.5), nlohmann::json(true)}) {
        j = validView();
        j["timestep"] = ts;
        EXPECT_NE(errorOf(j).find("timestep"), std::string::npos) << ts.dump();
    }
    j = validView();
    j["timestep"] = 2.0;  // JavaScript sends integers as doubles sometimes
    EXPECT_EQ(errorOf(j), "");
    for (auto w : {nlohmann::json(0), nlohmann::json(801), nlohmann::json(-5), nlohmann::json(10.5),
                   nlohmann::json(4294967297.0)}) {
        j = validView();
        j["width"] = w;
        EXPECT_NE(errorOf(j).find("width"), std::string::npos) << w.dump();
    }
    j = validView();
    j["height"] = 601;
    EXPECT_NE(errorOf(j).find("height"), std::string::npos);
}

TEST(Protocol, RejectsUnknownEnumValues) {
    auto j = validView();
    j["mode"] = "volume";
    EXPECT_NE(errorOf(j).find("mode"), std::string::npos);
    j = validView();
    j["diagnostic"] = "all";
    EXPECT_NE(errorOf(j).find("diagnostic"), std::string::npos);
    j = validView();
    j["effects"]["shadows"] = 1;
    EXPECT_NE(errorOf(j).find("effects.shadows"), std::string::npos);
    j = validView();
    j["interacting"] = "yes";
    EXPECT_NE(errorOf(j).find("interacting"), std::string::npos);
}

TEST(Protocol, ParsesTheTransferFunctionDvrAndMipSettings) {
    auto j = validView();
    j["mode"] = "dvr";
    auto r = parseClientMessage(j.dump(), limits());
    ASSERT_TRUE(std::holds_alternative<ClientMessage>(r)) << std::get<ProtocolError>(r).message;
    const ViewState v = std::get<ViewRequest>(std::get<ClientMessage>(r)).view;
    EXPECT_EQ(v.mode, RenderMode::kDvr);
    EXPECT_EQ(v.transfer.colormap, "viridis");
    ASSERT_EQ(v.transfer.opacity.size(), 3u);
    EXPECT_EQ(v.transfer.opacity[1], (std::pair<double, double>{0.4, 0.1}));
    EXPECT_EQ(v.dvr.window, (Window{10, 200}));
    EXPECT_EQ(v.dvr.step, 0.75);
    EXPECT_TRUE(v.dvr.preintegrated);
    EXPECT_TRUE(v.dvr.shading);
    EXPECT_EQ(v.mip.window, (Window{20, 250}));
    ASSERT_EQ(v.surfaces.size(), 1u);
    EXPECT_EQ(v.surfaces[0].isovalue, 60);
    EXPECT_EQ(v.surfaces[0].color, (Vec3{0.2, 0.5, 0.9}));
    // And back: toJson writes what parseViewState reads.
    nlohmann::json back = toJson(v);
    EXPECT_EQ(back["dvr"]["method"], "preintegrated");
    EXPECT_EQ(back["transfer_function"]["opacity"][2][1], 0.8);
    // The most points the page may send are accepted.
    j = validView();
    j["transfer_function"]["opacity"] = nlohmann::json::array();
    for (size_t i = 0; i < kMaxTfPoints; ++i)
        j["transfer_function"]["opacity"].push_back({double(i) / double(kMaxTfPoints - 1), 0.5});
    EXPECT_EQ(errorOf(j), "");
}

TEST(Protocol, RefusesBadTransferFunctionsAndWindowsNamingTheField) {
    struct Case {
        const char* path;   // JSON pointer to replace
        const char* value;  // its new value (JSON)
        const char* error;  // expected in the message
    };
    const Case cases[] = {
        {"/transfer_function/colormap", R"("rainbow")", "transfer_function.colormap: unknown colour map \"rainbow\""},
        {"/transfer_function/colormap", "3", "transfer_function.colormap: expected a string"},
        {"/transfer_function/opacity", "[]", "transfer_function.opacity: 0 points, expected 2 to 64"},
        {"/transfer_function/opacity", "[[0, 0]]", "transfer_function.opacity: 1 points"},
        {"/transfer_function/opacity", R"([[0, 0], [0.5, 1.5], [1, 1]])",
         "transfer_function.opacity[1]: opacity 1.5 is outside [0, 1]"},
        {"/transfer_function/opacity", R"([[0, 0], [0.5, -0.1], [1, 1]])",
         "transfer_function.opacity[1]: opacity -0.1 is outside [0, 1]"},
        {"/transfer_function/opacity", R"([[0, 0], [0.6, 0], [0.5, 0], [1, 1]])",
         "transfer_function.opacity[2]: positions must increase"},
        {"/transfer_function/opacity", R"([[0, 0], [0.5, 0], [0.5, 1], [1, 1]])",
         "transfer_function.opacity[2]: positions must increase"},
        {"/transfer_function/opacity", R"([[0, 0], [1.5, 0]])", "transfer_function.opacity[1]: position 1.5"},
        {"/transfer_function/opacity", R"([[0.1, 0], [1, 1]])", "first point must be at 0 and the last at 1"},
        {"/transfer_function/opacity", R"([[0, 0], [0.5, "a"], [1, 1]])",
         "transfer_function.opacity[1][1]: expected a number"},
        {"/transfer_function/opacity", R"([[0, 0], [0.5], [1, 1]])", "transfer_function.opacity[1]: expected [x, opacity]"},
        {"/transfer_function/opacity", R"([[0, 0], [null, 0], [1, 1]])",
         "transfer_function.opacity[1][0]: expected a number"},
        {"/transfer_function/gamma", "2", "transfer_function: unknown field \"gamma\""},
        {"/dvr/window", "[200, 10]", "dvr.window: [200, 10] must have lo < hi"},
        {"/dvr/window", "[10, 10]", "dvr.window: [10, 10] must have lo < hi"},
        {"/dvr/window", R"([0, "255"])", "dvr.window[1]: expected a number"},
        {"/dvr/window", "[0, 1e9]", "dvr.window: 1e+09 is outside"},
        {"/dvr/window", "[0]", "dvr.window: expected [lo, hi]"},
        {"/dvr/step", "0.01", "dvr.step: 0.01 voxels is outside [0.1, 4]"},
        {"/dvr/step", "5", "dvr.step: 5 voxels is outside"},
        {"/dvr/step", "\"fine\"", "dvr.step: expected a number"},
        {"/dvr/method", "\"exact\"", "dvr.method: expected \"sampled\" or \"preintegrated\""},
        {"/dvr/shading", "1", "dvr.shading: expected true or false"},
        {"/dvr/early_termination", "0.5", "dvr: unknown field \"early_termination\""},
        {"/mip/window", "[5, 1]", "mip.window: [5, 1] must have lo < hi"},
        {"/mip/color", "[1, 1, 1]", "mip: unknown field \"color\""},
        {"/surfaces", "{}", "surfaces: expected a list of {isovalue, color}"},
        {"/surfaces/0/isovalue", "300", "surfaces[0].isovalue: 300 is outside the data range [0, 255]"},
        {"/surfaces/0/isovalue", "null", "surfaces[0].isovalue: expected a number"},
        {"/surfaces/0/color", "[1, 0.5]", "surfaces[0].color: expected [r, g, b]"},
        {"/surfaces/0/color", "[1, 0.5, 1.5]", "surfaces[0].color[2]: 1.5 is outside [0, 1]"},
        {"/surfaces/0/color", R"([1, "red", 0])", "surfaces[0].color[1]: expected a number"},
        {"/surfaces/0/shine", "1", "surfaces[0]: unknown field \"shine\""},
        {"/surfaces/1", "3", "surfaces[1]: expected an object"},
    };
    for (const Case& c : cases) {
        auto j = validView();
        j[nlohmann::json::json_pointer(c.path)] = nlohmann::json::parse(c.value);
        EXPECT_NE(errorOf(j).find(c.error), std::string::npos) << c.path << " = " << c.value << ": " << errorOf(j);
    }
    // Too many surfaces; a missing field of one.
    {
        auto k = validView();
        for (int i = 0; i < 7; ++i) k["surfaces"].push_back({{"isovalue", 10 * i}, {"color", {0.5, 0.5, 0.5}}});
        EXPECT_NE(errorOf(k).find("surfaces: 8 added surfaces, at most 7 (8 with the first)"), std::string::npos)
            << errorOf(k);
        k["surfaces"].erase(7);
        EXPECT_EQ(errorOf(k), "");
        k["surfaces"][0].erase("color");
        EXPECT_NE(errorOf(k).find("surfaces[0].color: missing"), std::string::npos) << errorOf(k);
    }
    // Too many points.
    auto j = validView();
    j["transfer_function"]["opacity"] = nlohmann::json::array();
    for (size_t i = 0; i <= kMaxTfPoints; ++i)
        j["transfer_function"]["opacity"].push_back({double(i) / double(kMaxTfPoints), 0.5});
    EXPECT_NE(errorOf(j).find("transfer_function.opacity: 65 points, expected 2 to 64"), std::string::npos) << errorOf(j);
    for (const char* f : {"window", "step", "method", "shading"}) {
        j = validView();
        j["dvr"].erase(f);
        EXPECT_NE(errorOf(j).find(std::string("dvr.") + f + ": missing"), std::string::npos) << f;
    }
    j = validView();
    j["transfer_function"].erase("opacity");
    EXPECT_NE(errorOf(j).find("transfer_function.opacity: missing"), std::string::npos);
}

TEST(Protocol, ASceneRequestCarriesAViewAndIsAnsweredWithItsSceneFile) {
    auto j = validView();
    j["type"] = "scene";
    j.erase("interacting");
    auto r = parseClientMessage(j.dump(), limits());
    ASSERT_TRUE(std::holds_alternative<ClientMessage>(r)) << std::get<ProtocolError>(r).message;
    const auto* sc = std::get_if<SceneRequest>(&std::get<ClientMessage>(r));
    ASSERT_NE(sc, nullptr);
    EXPECT_EQ(sc->seq, 7u);
    EXPECT_EQ(sc->view.transfer.colormap, "viridis");
    // The same rules as a view: a bad transfer function is refused, naming the field.
    j["transfer_function"]["opacity"][1][1] = 2;
    EXPECT_NE(errorOf(j).find("transfer_function.opacity[1]: opacity 2 is outside [0, 1]"), std::string::npos)
        << errorOf(j);
    j = validView();
    j["type"] = "scene";  // "interacting" belongs to a view request only
    EXPECT_NE(errorOf(j).find("unknown field \"interacting\""), std::string::npos) << errorOf(j);

    const ViewState v = std::get<SceneRequest>(std::get<ClientMessage>(r)).view;
    const nlohmann::json scene = sceneJson(v, "x.vmdsm");
    auto reply = nlohmann::json::parse(sceneMessage(7, scene));
    EXPECT_EQ(reply["type"], "scene");
    EXPECT_EQ(reply["seq"], 7);
    EXPECT_EQ(reply["scene"]["mode"], "mip");
    EXPECT_EQ(reply["scene"]["transfer_function"]["colormap"], "viridis");
    EXPECT_EQ(reply["scene"]["mip"]["window"][1], 250);
    EXPECT_EQ(reply["scene"]["dvr"]["method"], "preintegrated");
    ASSERT_EQ(reply["scene"]["surfaces"].size(), 2u);  // the slider's and the added one
    EXPECT_EQ(reply["scene"]["surfaces"][1]["isovalue"], 60);
    EXPECT_EQ(reply["scene"]["effects"].size(), 0u);  // a MIP takes none
    // A scene file as it is: the renderer's parser takes it and gives the viewer's look back.
    auto parsed = render::parseScene(scene, "");
    ASSERT_TRUE(parsed.ok()) << parsed.message();
    const render::FrameSpec want = TileRendererSource::fromView(v);
    const render::FrameSpec& got = parsed->frame;
    EXPECT_EQ(got.mode, want.mode);
    EXPECT_EQ(got.width, want.width);
    EXPECT_EQ(got.mip.lo, want.mip.lo);
    EXPECT_EQ(got.mip.hi, want.mip.hi);
    EXPECT_EQ(got.dvr.lo, want.dvr.lo);
    EXPECT_EQ(got.dvr.step, want.dvr.step);
    EXPECT_EQ(got.dvr.preintegrated, want.dvr.preintegrated);
    EXPECT_EQ(got.dvr.shading, want.dvr.shading);
    ASSERT_EQ(got.lights.size(), want.lights.size());
    EXPECT_EQ(got.lights[0].direction, want.lights[0].direction);
    EXPECT_EQ(got.background, want.background);
    ASSERT_TRUE(got.dvr.transfer);
    for (double t : {0.0, 0.2, 0.4, 0.7, 1.0}) {
        EXPECT_EQ(got.dvr.transfer->opacity(t), want.dvr.transfer->opacity(t));
        EXPECT_EQ(got.dvr.transfer->color(t), want.dvr.transfer->color(t));
    }
    ASSERT_EQ(got.surfaces.size(), want.surfaces.size());
    EXPECT_EQ(got.surfaces[1].color, want.surfaces[1].color);
}

TEST(Protocol, HelloCarriesTheRenderersColourMaps) {
    DataInfo info;
    Histogram h;
    auto j = nlohmann::json::parse(helloMessage(info, h, ViewState{}, limits(), "src"));
    const auto names = render::TransferFunction::presetNames();
    ASSERT_EQ(j["colormaps"].size(), names.size());
    for (size_t i = 0; i < names.size(); ++i) {
        EXPECT_EQ(j["colormaps"][i]["name"], names[i]);
        EXPECT_GE(j["colormaps"][i]["points"].size(), 2u);
        EXPECT_EQ(j["colormaps"][i]["points"][0].size(), 4u);
    }
    EXPECT_EQ(j["limits"]["maxTfPoints"], kMaxTfPoints);
    EXPECT_EQ(j["view"]["mode"], "iso");
    EXPECT_EQ(j["view"]["transfer_function"]["colormap"], "grayscale");
}

TEST(Protocol, ErrorRepliesAreValidJsonEvenForHostileInput) {
    const std::string hostile = "\xff\xfe\"}]";
    const std::string e = errorMessage("unknown field \"" + hostile + "\"", 3);
    auto j = nlohmann::json::parse(e, nullptr, false);
    ASSERT_FALSE(j.is_discarded()) << e;
    EXPECT_EQ(j["type"], "error");
    EXPECT_EQ(j["seq"], 3);
    auto k = nlohmann::json::parse(errorMessage("x", std::nullopt));
    EXPECT_TRUE(k["seq"].is_null());
}

TEST(Protocol, FramePacketLayout) {
    const std::vector<uint8_t> payload{1, 2, 3};
    const auto p = packFrame("{\"a\":1}", payload);
    ASSERT_EQ(p.size(), 4 + 7 + 3u);
    EXPECT_EQ(p[0], 7);
    EXPECT_EQ(p[1], 0);
    EXPECT_EQ(std::string(p.begin() + 4, p.begin() + 11), "{\"a\":1}");
    EXPECT_EQ(p[11], 1);
    EXPECT_EQ(p[13], 3);
}

TEST(Protocol, HelloCarriesDatasetHistogramAndView) {
    DataInfo info;
    info.name = "x.vmdsm";
    info.dims = {4, 5, 6};
    info.valueMax = 9;
    Histogram h;
    h.max = 9;
    h.counts = {1, 2, 3};
    ViewState v;
    auto j = nlohmann::json::parse(helloMessage(info, h, v, limits(), "src"));
    EXPECT_EQ(j["type"], "hello");
    EXPECT_EQ(j["dataset"]["dims"][2], 6);
    EXPECT_EQ(j["histogram"]["counts"].size(), 3u);
    EXPECT_EQ(j["view"]["width"], 512);
    EXPECT_EQ(j["limits"]["maxWidth"], 800);
    EXPECT_EQ(j["source"], "src");
}

}  // namespace
}  // namespace vmdsm::viewer
