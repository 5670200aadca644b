// The transfer function: interpolation against hand-computed values, the colour maps, every
// malformed input named, and the MIP coloured through it (grayscale equals the plain MIP).
#include "render/transfer_function.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <random>

#include <nlohmann/json.hpp>

#include "render/scene.h"
#include "render/tile_renderer.h"
#include "test_volumes.h"

namespace vmdsm::render {
namespace {

using nlohmann::json;

TEST(TransferFunction, InterpolatesLinearlyBetweenItsPoints) {
    auto tf = TransferFunction::fromJson(
        json::parse(R"({"points": [[0, 0, 0, 0, 0], [0.5, 1, 0, 0, 1], [1, 1, 1, 1, 1]]})"), "tf");
    ASSERT_TRUE(tf.ok()) << tf.message();
    EXPECT_EQ(tf->color(0.25), Vec3(0.5, 0, 0));
    EXPECT_DOUBLE_EQ(tf->opacity(0.25), 0.5);
    EXPECT_EQ(tf->color(0.75), Vec3(1, 0.5, 0.5));
    EXPECT_EQ(tf->color(0.5), Vec3(1, 0, 0));
    EXPECT_EQ(tf->color(-3), Vec3(0, 0, 0));  // clamped
    EXPECT_EQ(tf->color(7), Vec3(1, 1, 1));
    // An opacity curve replaces the points' opacities.
    auto o = TransferFunction::fromJson(
        json::parse(R"({"colormap": "hot", "opacity": [[0, 0], [0.8, 0.4], [1, 1]]})"), "tf");
    ASSERT_TRUE(o.ok()) << o.message();
    EXPECT_DOUBLE_EQ(o->opacity(0.4), 0.2);
    EXPECT_DOUBLE_EQ(o->opacity(0.9), 0.7);
}

TEST(TransferFunction, EveryColourMapBuildsAndViridisHasItsEnds) {
    for (const std::string& name : TransferFunction::presetNames()) {
        auto tf = TransferFunction::preset(name, "tf");
        ASSERT_TRUE(tf.ok()) << name << ": " << tf.message();
        EXPECT_DOUBLE_EQ(tf->opacity(0.3), 1.0) << name;
    }
    auto v = TransferFunction::preset("viridis", "tf");
    ASSERT_TRUE(v.ok());
    EXPECT_NEAR(v->color(0).r, 0.267004, 1e-12);
    EXPECT_NEAR(v->color(1).g, 0.906157, 1e-12);
    auto g = TransferFunction::preset("grayscale", "tf");
    EXPECT_EQ(g->color(0.3), Vec3(0.3));
    auto bad = TransferFunction::preset("rainbow-ish", "transfer_function.colormap");
    ASSERT_FALSE(bad.ok());
    EXPECT_NE(bad.message().find("transfer_function.colormap: unknown colour map \"rainbow-ish\""),
              std::string::npos) << bad.message();
    EXPECT_NE(bad.message().find("viridis"), std::string::npos) << bad.message();
}

TEST(TransferFunction, MalformedInputIsNamed) {
    const std::pair<const char*, const char*> cases[] = {
        {R"({"points": [[0, 0, 0, 0, 1], [0.6, 1, 1, 1, 1], [0.4, 1, 1, 1, 1], [1, 1, 1, 1, 1]]})",
         "points[2]: positions must increase"},
        {R"({"points": [[0, 0, 0, 0, 1.5], [1, 1, 1, 1, 1]]})", "points[0]: opacity 1.5"},
        {R"({"points": [[0, 0, -0.1, 0, 1], [1, 1, 1, 1, 1]]})", "points[0]: colour component"},
        {R"({"points": []})", "at least two points"},
        {R"({"points": [[0, 0, 0, 0, 1]]})", "at least two points"},
        {R"({"points": [[0.1, 0, 0, 0, 1], [1, 1, 1, 1, 1]]})", "first point must be at 0"},
        {R"({"points": [[0, 0, 0, 1], [1, 1, 1, 1, 1]]})", "points[0]: must be [x, r, g, b, opacity]"},
        {R"({"points": [[0, 0, "red", 0, 1], [1, 1, 1, 1, 1]]})", "element 2 is not a number"},
        {R"({"colormap": "viridis", "points": []})", "exactly one of"},
        {R"({})", "exactly one of"},
        {R"({"colormap": 3})", "colormap: must be a name"},
        {R"({"colormap": "jet", "opacity": [[0, 0], [1, 2]]})", "opacity[1]: opacity 2"},
        {R"({"colormap": "jet", "opacity": [[0, 0]]})", "at least two"},
        {R"({"colormap": "jet", "gamma": 2})", "unknown field \"gamma\""},
        {R"([1, 2])", "must be an object"},
    };
    for (const auto& [text, want] : cases) {
        auto tf = TransferFunction::fromJson(json::parse(text), "transfer_function");
        ASSERT_FALSE(tf.ok()) << text;
        EXPECT_NE(tf.message().find("transfer_function"), std::string::npos) << tf.message();
        EXPECT_NE(tf.message().find(want), std::string::npos) << text << " -> " << tf.message();
    }
    // NaN cannot be written in JSON; from code it is refused too.
    const double nan = std::numeric_limits<double>::quiet_NaN();
    auto n = TransferFunction::fromPoints({{0, Vec3(0), 1}, {1, Vec3(nan, 0, 0), 1}}, "tf");
    ASSERT_FALSE(n.ok());
    EXPECT_NE(n.message().find("tf[1]: colour component"), std::string::npos) << n.message();
    // The scene parser names the field.
    const std::string scene =
        R"({"isovalue": 1, "mode": "mip", "transfer_function": {"colormap": "x"}})";
    auto sc = parseScene(scene, std::string("s.json"));
    ASSERT_FALSE(sc.ok());
    EXPECT_NE(sc.message().find("transfer_function.colormap"), std::string::npos) << sc.message();
}

TEST(TransferFunction, MipColoursItsMaximumThroughIt) {
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<float> u(0, 1);
    std::vector<float> noise(20 * 18 * 22);
    for (float& v : noise) v = u(rng) < 0.05f ? 100 * u(rng) : 5 * u(rng);
    auto vol = testing::MemVolume::make({20, 18, 22}, [&](uint64_t x, uint64_t y, uint64_t z) {
        return noise[(x * 18 + y) * 22 + z];
    });
    FrameSpec spec;
    spec.mode = Mode::kMip;
    spec.width = 40;
    spec.height = 36;
    spec.camera.eye = {10, 9, -30};
    spec.camera.target = {10, 9, 10};
    spec.camera.up = {0, 1, 0};
    spec.mip.lo = 0;
    spec.mip.hi = 100;
    spec.background = {0.2, 0.1, 0.3};
    auto renderAll = [&](const FrameSpec& s) {
        auto ctx = FrameContext::create(s, vol->view());
        EXPECT_TRUE(ctx.ok()) << ctx.message();
        auto acc = vol->access();
        TileRenderer<volume::PointerAccess<float>> r(*ctx, acc);
        std::vector<Pixel> out;
        for (int y = 0; y < s.height; ++y)
            for (int x = 0; x < s.width; ++x) out.push_back(r.renderPixel(x, y));
        return out;
    };
    const std::vector<Pixel> plain = renderAll(spec);
    FrameSpec gray = spec;
    gray.mip.transfer =
        std::make_shared<const TransferFunction>(*TransferFunction::preset("grayscale", "tf"));
    const std::vector<Pixel> viaTf = renderAll(gray);
    // A constant colour at half opacity: half of it over half of the background.
    FrameSpec half = spec;
    half.mip.transfer = std::make_shared<const TransferFunction>(*TransferFunction::fromPoints(
        {{0, Vec3(0.8, 0.4, 0.0), 0.5}, {1, Vec3(0.8, 0.4, 0.0), 0.5}}, "tf"));
    const std::vector<Pixel> halfTf = renderAll(half);
    size_t hits = 0;
    for (size_t i = 0; i < plain.size(); ++i) {
        for (int c = 0; c < 3; ++c) EXPECT_EQ(viaTf[i].rgb[c], plain[i].rgb[c]) << "pixel " << i;
        if (!plain[i].hit()) continue;
        ++hits;
        const float want[3] = {float(0.4 + 0.1), float(0.2 + 0.05), float(0.0 + 0.15)};
        for (int c = 0; c < 3; ++c) EXPECT_FLOAT_EQ(halfTf[i].rgb[c], want[c]) << "pixel " << i;
    }
    EXPECT_GT(hits, 500u);
}

}  // namespace
}  // namespace vmdsm::render
