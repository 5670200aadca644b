// Smooth normals (FrameSpec::normals = kSmooth, render/smooth_gradient.h): exact for a linear
// field also at the volume's faces; on a quantised sphere (the terracing of 8-bit data) closer to
// the analytic normal than the cell gradient, through the whole renderer; the image the same for
// any thread count and for batched access, with the traversal unchanged. Also the scene's
// "normals" key, the "headlight" light type and the default key and fill lights.
#include "render/smooth_gradient.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "render/scene.h"
#include "render/thread_pool.h"
#include "render/tile_renderer.h"
#include "test_volumes.h"

namespace vmdsm::render {
namespace {

using testing::MemVolume;

TEST(SmoothNormals, ALinearFieldIsExactEverywhereIncludingTheFaces) {
    const volume::Dims3 dims{9, 7, 6};
    auto vol = MemVolume::make(dims, [](uint64_t x, uint64_t y, uint64_t z) {
        return float(2.0 * double(x) - 3.0 * double(y) + 0.5 * double(z));
    });
    ASSERT_TRUE(vol);
    auto acc = vol->access();
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(0, 1);
    int faces = 0;
    for (int n = 0; n < 500; ++n) {
        const int64_t cell[3] = {int64_t(rng() % (dims[0] - 1)), int64_t(rng() % (dims[1] - 1)),
                                 int64_t(rng() % (dims[2] - 1))};
        faces += cell[0] == 0 || cell[1] == 0 || cell[2] == int64_t(dims[2]) - 2;
        const double p[3] = {u(rng), u(rng), u(rng)};
        double g[3];
        smoothGradient(acc, volume::Dims3{0, 0, 0}, dims, cell, p, g);
        EXPECT_NEAR(g[0], 2.0, 1e-12);
        EXPECT_NEAR(g[1], -3.0, 1e-12);
        EXPECT_NEAR(g[2], 0.5, 1e-12);
    }
    EXPECT_GT(faces, 50);  // the one-sided differences were exercised
}

// A sphere whose field is quantised to whole numbers, as 8-bit data is: f = round(4·|x − c|).
std::unique_ptr<MemVolume> quantisedSphere() {
    return MemVolume::make({40, 40, 40}, [](uint64_t x, uint64_t y, uint64_t z) {
        const double dx = double(x) - 19.3, dy = double(y) - 19.6, dz = double(z) - 19.1;
        return float(std::round(4.0 * std::sqrt(dx * dx + dy * dy + dz * dz)));
    });
}

FrameSpec sphereSpec(Normals normals) {
    FrameSpec s;
    s.width = 48;
    s.height = 40;
    s.camera.eye = {-40, 55, 45};
    s.camera.target = {19.3, 19.6, 19.1};
    s.camera.up = {0, 0, 1};
    s.camera.fovDeg = 40;
    s.surfaces = {Surface{50.5}};  // radius ≈ 12.6 voxels
    s.normals = normals;
    return s;
}

struct Rendered {
    std::vector<Pixel> px;
    RenderCounters counters;
};

template <class Access>
Rendered renderAll(const FrameSpec& s, const VolumeView& view, Access acc) {
    auto ctx = FrameContext::create(s, view);
    EXPECT_TRUE(ctx.ok()) << ctx.message();
    Rendered out;
    if (!ctx.ok()) return out;
    TileRenderer<Access> r(*ctx, acc);
    for (int y = 0; y < s.height; ++y)
        for (int x = 0; x < s.width; ++x) out.px.push_back(r.renderPixel(x, y));
    out.counters = r.counters();
    return out;
}

// Mean angle (degrees) between each hit's normal and the analytic one at the hit. The renderer's
// normal points down the field (−gradient), here towards the centre, where the field is low.
double meanAngleError(const FrameSpec& s, const std::vector<Pixel>& px, int& hits) {
    auto cam = Camera::create(s.camera, s.width, s.height);
    EXPECT_TRUE(cam.ok());
    double sum = 0;
    hits = 0;
    for (int y = 0; y < s.height; ++y)
        for (int x = 0; x < s.width; ++x) {
            const Pixel& p = px[size_t(y) * size_t(s.width) + size_t(x)];
            if (!p.hit()) continue;
            const Ray r = cam->ray(x + 0.5, y + 0.5);
            const Vec3 q = r.origin + r.dir * p.depth;
            Vec3 n = Vec3(19.3, 19.6, 19.1) - q;
            n = n / std::sqrt(n.x * n.x + n.y * n.y + n.z * n.z);
            const double c = n.x * p.normal[0] + n.y * p.normal[1] + n.z * p.normal[2];
            sum += std::acos(std::clamp(c, -1.0, 1.0)) * 180.0 / M_PI;
            ++hits;
        }
    return hits ? sum / hits : 0;
}

TEST(SmoothNormals, AQuantisedSphereIsCloserToTheAnalyticNormalsThanTheCellGradient) {
    auto vol = quantisedSphere();
    ASSERT_TRUE(vol);
    const FrameSpec cs = sphereSpec(Normals::kCell), ss = sphereSpec(Normals::kSmooth);
    const Rendered cell = renderAll(cs, vol->view(), vol->access());
    const Rendered smooth = renderAll(ss, vol->view(), vol->access());
    int hc = 0, hs = 0;
    const double ec = meanAngleError(cs, cell.px, hc), es = meanAngleError(ss, smooth.px, hs);
    ASSERT_GT(hc, 200);
    EXPECT_EQ(hc, hs);  // the same hits: only the shading differs
    EXPECT_EQ(cell.counters.cellsVisited, smooth.counters.cellsVisited);
    // Measured: 5.0° with the cell gradient, 1.9° smooth.
    EXPECT_LT(es, 0.5 * ec) << "cell " << ec << "°, smooth " << es << "°";
    std::printf("mean normal error: cell %.2f°, smooth %.2f° over %d hits\n", ec, es, hc);
    EXPECT_LT(es, 3.0);
    for (size_t i = 0; i < cell.px.size(); ++i)
        EXPECT_EQ(cell.px[i].depth, smooth.px[i].depth) << "pixel " << i;
}

TEST(SmoothNormals, SameImageForAnyThreadCountAndForBatchedAccess) {
    auto vol = quantisedSphere();
    ASSERT_TRUE(vol);
    FrameSpec s = sphereSpec(Normals::kSmooth);
    s.effects = effect::kPhong | effect::kShadows;
    auto ctx = FrameContext::create(s, vol->view());
    ASSERT_TRUE(ctx.ok()) << ctx.message();
    auto render = [&](unsigned threads) {
        RenderThreadPool pool("smoothtest");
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
    const Rendered batched = renderAll(
        s, vol->view(), testing::BatchedAccess<volume::PointerAccess<float>>(vol->access()));
    ASSERT_EQ(batched.px.size() * 3, one.size());
    for (size_t i = 0; i < batched.px.size(); ++i)
        for (int c = 0; c < 3; ++c) ASSERT_EQ(batched.px[i].rgb[c], one[i * 3 + c]) << "pixel " << i;
    // And it is a different picture from the cell gradient's.
    FrameSpec cs = s;
    cs.normals = Normals::kCell;
    const Rendered cell = renderAll(cs, vol->view(), vol->access());
    int differ = 0;
    for (size_t i = 0; i < cell.px.size(); ++i) differ += cell.px[i].rgb[0] != batched.px[i].rgb[0];
    EXPECT_GT(differ, 100);
}

TEST(SmoothNormals, SceneKeyHeadlightAndDefaultLights) {
    auto sm = parseScene(std::string(R"({"isovalue": 1, "normals": "smooth"})"), "s.json");
    ASSERT_TRUE(sm.ok()) << sm.message();
    EXPECT_EQ(sm->frame.normals, Normals::kSmooth);
    auto def = parseScene(std::string(R"({"isovalue": 1})"), "s.json");
    ASSERT_TRUE(def.ok());
    EXPECT_EQ(def->frame.normals, Normals::kCell);
    auto bad = parseScene(std::string(R"({"isovalue": 1, "normals": "phong"})"), "s.json");
    ASSERT_FALSE(bad.ok());
    EXPECT_NE(bad.message().find("s.json: normals: unknown \"phong\""), std::string::npos)
        << bad.message();
    auto head = parseScene(std::string(R"({"isovalue": 1, "lights": [{"type": "headlight"}]})"), "");
    ASSERT_TRUE(head.ok()) << head.message();
    ASSERT_EQ(head->frame.lights.size(), 1u);
    EXPECT_EQ(head->frame.lights[0].type, LightType::kHeadlight);
    auto headDir = parseScene(
        std::string(R"({"isovalue": 1, "lights": [{"type": "headlight", "direction": [1, 0, 0]}]})"),
        "");
    ASSERT_FALSE(headDir.ok());
    EXPECT_NE(headDir.message().find("lights[0]: a headlight follows the view"), std::string::npos)
        << headDir.message();

    auto vol = quantisedSphere();
    FrameSpec s = sphereSpec(Normals::kCell);
    s.lights.clear();
    auto ctx = FrameContext::create(s, vol->view());
    ASSERT_TRUE(ctx.ok());
    // The default: a key light from above left of the camera and a weaker fill light, not a
    // headlight (which would light along the view and hide every shadow).
    ASSERT_EQ(ctx->lights().size(), 2u);
    const Vec3 toKey = ctx->lights()[0].dir, f = ctx->camera().forward();
    const Vec3 r = ctx->camera().right(), u = ctx->camera().up();
    EXPECT_LT(toKey.x * f.x + toKey.y * f.y + toKey.z * f.z, -0.5);  // behind the camera, ...
    EXPECT_LT(toKey.x * r.x + toKey.y * r.y + toKey.z * r.z, -0.2);  // ... to its left ...
    EXPECT_GT(toKey.x * u.x + toKey.y * u.y + toKey.z * u.z, 0.3);   // ... and above
    EXPECT_GT(ctx->lights()[0].radiance.x, 3 * ctx->lights()[1].radiance.x);
    s.lights = {Light{LightType::kHeadlight}};
    auto hctx = FrameContext::create(s, vol->view());
    ASSERT_TRUE(hctx.ok());
    ASSERT_EQ(hctx->lights().size(), 1u);
    EXPECT_EQ(hctx->lights()[0].type, LightType::kDirectional);
    const Vec3 back = -hctx->camera().forward();
    EXPECT_NEAR(hctx->lights()[0].dir.x, back.x, 1e-15);
    EXPECT_NEAR(hctx->lights()[0].dir.y, back.y, 1e-15);
    EXPECT_NEAR(hctx->lights()[0].dir.z, back.z, 1e-15);
}

}  // namespace
}  // namespace vmdsm::render
