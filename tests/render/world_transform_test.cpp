// Volumes placed in the world by an index-to-world transform (VolumeView::indexToWorld): the
// camera and lights are given in world coordinates and rays are traced in index space. Oracle:
// two analytic spheres of different sizes (so a mirrored image would not match) in a volume
// whose transform is oblique, and one that is also left-handed (flipped); every pixel's hit and
// depth must be where the world-space spheres say, and the normals are world normals. And a
// volume under a rotation or flip of its axes renders as the same data resampled by hand onto an
// axis-aligned grid (the voxels permuted), pixel for pixel.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <functional>

#include <glm/geometric.hpp>

#include "render/tile_renderer.h"
#include "test_volumes.h"

namespace vmdsm::render {
namespace {

using testing::MemVolume;

struct Ball {
    double c[3];
    double r;  // voxels
};
constexpr Ball kBig{{12, 16, 15}, 8}, kSmall{{24, 15, 17}, 4.5};

std::unique_ptr<MemVolume> twoBalls() {
    return MemVolume::make({33, 32, 31}, [](uint64_t x, uint64_t y, uint64_t z) {
        auto f = [&](const Ball& b) {
            const double dx = double(x) - b.c[0], dy = double(y) - b.c[1], dz = double(z) - b.c[2];
            return b.r - std::sqrt(dx * dx + dy * dy + dz * dz);
        };
        return float(std::max(f(kBig), f(kSmall)));
    });
}

// Rotation by `deg` about the unit axis `u` (Rodrigues), times diag(flip), times the spacing.
volume::WorldTransform oblique(double deg, Vec3 u, double flipY, double spacing, Vec3 origin) {
    u /= std::sqrt(u.x * u.x + u.y * u.y + u.z * u.z);
    const double a = deg * M_PI / 180, c = std::cos(a), s = std::sin(a);
    const double R[3][3] = {
        {c + u.x * u.x * (1 - c), u.x * u.y * (1 - c) - u.z * s, u.x * u.z * (1 - c) + u.y * s},
        {u.y * u.x * (1 - c) + u.z * s, c + u.y * u.y * (1 - c), u.y * u.z * (1 - c) - u.x * s},
        {u.z * u.x * (1 - c) - u.y * s, u.z * u.y * (1 - c) + u.x * s, c + u.z * u.z * (1 - c)}};
    volume::WorldTransform t;
    const double f[3] = {1, flipY, 1};
    for (int r = 0; r < 3; ++r) {
        for (int k = 0; k < 3; ++k) t.m[size_t(r)][size_t(k)] = R[r][k] * f[k] * spacing;
        t.m[size_t(r)][3] = origin[r];
    }
    return t;
}

// The nearest t > 0 at which the world ray meets either world sphere, and how far the ray passes
// from the nearest silhouette (to skip pixels too close to an edge to judge).
struct Expect {
    bool hit = false;
    double t = 0;
    Vec3 normal{0.0};
    double margin = 1e9;
    double tOther = 1e30;  // distance of the hit from the other ball's surface
};
Expect expected(const Ray& ray, const volume::WorldTransform& m, double spacing) {
    Expect e;
    e.t = 1e30;
    Vec3 centres[2];
    double radii[2];
    int which = -1;
    int i = 0;
    for (const Ball& b : {kBig, kSmall}) {
        const auto w = m.apply(b.c[0], b.c[1], b.c[2]);
        const Vec3 c(w[0], w[1], w[2]);
        const double r = b.r * spacing;
        centres[i] = c;
        radii[i] = r;
        const Vec3 oc = ray.origin - c;
        const double bq = glm::dot(oc, ray.dir);
        const double closest = std::sqrt(std::max(0.0, glm::dot(oc, oc) - bq * bq));
        e.margin = std::min(e.margin, std::fabs(closest - r));
        const double disc = bq * bq - (glm::dot(oc, oc) - r * r);
        const double t = disc < 0 ? -1 : -bq - std::sqrt(disc);
        if (t > 0 && t < e.t) {
            e.hit = true;
            e.t = t;
            e.normal = (ray.at(t) - c) / r;
            which = i;
        }
        ++i;
    }
    if (which >= 0) {  // how far the hit is from the other ball's surface (the crease)
        const Vec3 d = ray.at(e.t) - centres[1 - which];
        e.tOther = std::fabs(std::sqrt(glm::dot(d, d)) - radii[1 - which]);
    }
    return e;
}

void checkAgainstSpheres(const volume::WorldTransform& m, double spacing, Projection proj) {
    auto vol = twoBalls();
    ASSERT_TRUE(vol);
    vol->spacing = {spacing, spacing, spacing};
    VolumeView view = vol->view();
    view.indexToWorld = m;
    std::array<double, 3> lo{}, hi{};
    m.worldBox(vol->layout.dims(), lo, hi);
    const Vec3 centre((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2);
    FrameSpec spec;
    spec.width = 72;
    spec.height = 64;
    spec.camera.projection = proj;
    spec.camera.target = centre;
    spec.camera.eye = centre + Vec3(30, -70, 25) * spacing;
    spec.camera.up = {0, 0, 1};
    spec.camera.fovDeg = 35;
    spec.camera.height = 45 * spacing;
    spec.surfaces = {Surface{0.0, Vec3(1.0)}};
    auto ctx = FrameContext::create(spec, view);
    ASSERT_TRUE(ctx.ok()) << ctx.message();
    EXPECT_TRUE(ctx->mapped());
    auto world = Camera::create(spec.camera, spec.width, spec.height);
    ASSERT_TRUE(world.ok());
    auto acc = vol->access();
    TileRenderer<volume::PointerAccess<float>> r(*ctx, acc);
    Framebuffer fb(spec.width, spec.height);
    for (int i = 0; i < ctx->numTiles(); ++i) r.render(ctx->tile(i), fb);
    int hits = 0, judged = 0;
    for (int y = 0; y < spec.height; ++y)
        for (int x = 0; x < spec.width; ++x) {
            const Expect e = expected(world->ray(x + 0.5, y + 0.5), m, spacing);
            if (e.margin < 0.6 * spacing) continue;  // at a silhouette: the grid decides
            if (e.hit && e.tOther < 2 * spacing) continue;  // at the crease where the balls meet
            ++judged;
            const Pixel& p = fb.at(x, y);
            ASSERT_EQ(p.hit(), e.hit) << "pixel " << x << "," << y;
            if (!e.hit) continue;
            ++hits;
            EXPECT_NEAR(p.depth, e.t, 0.15 * spacing) << "pixel " << x << "," << y;
            const Vec3 n(p.normal[0], p.normal[1], p.normal[2]);
            EXPECT_GT(glm::dot(n, e.normal), 0.98) << "pixel " << x << "," << y;
        }
    EXPECT_GT(hits, 300);
    EXPECT_GT(judged, spec.width * spec.height * 3 / 4);
}

TEST(WorldTransform, ObliqueVolumeHitsWhereTheWorldSpheresAre) {
    checkAgainstSpheres(oblique(40, Vec3(1, 2, 3), 1, 1.5, Vec3(100, -50, 20)), 1.5,
                        Projection::kPerspective);
    checkAgainstSpheres(oblique(-65, Vec3(-2, 1, 0.5), 1, 0.7, Vec3(-3, 8, 1000)), 0.7,
                        Projection::kOrthographic);
}

TEST(WorldTransform, FlippedVolumeIsNotMirrored) {
    const auto m = oblique(25, Vec3(0, 1, 1), -1, 1.25, Vec3(10, 20, 30));
    ASSERT_LT(m.determinant(), 0);
    checkAgainstSpheres(m, 1.25, Projection::kPerspective);
    checkAgainstSpheres(m, 1.25, Projection::kOrthographic);
}

// Volume A under a transform that rotates (or flips) its axes, placed so that its world box is
// [0, ext]; volume B is A's voxels rearranged by hand onto the axis-aligned grid that fills the
// same world box, with no transform. Trilinear interpolation is unchanged by permuting or
// reversing axes, so both images must agree: the same pixels hit, the depths within rounding,
// the same colours and normals.
void expectSameAsResampled(const volume::WorldTransform& m, const volume::Dims3& bDims,
                           const std::function<std::array<uint64_t, 3>(uint64_t, uint64_t,
                                                                       uint64_t)>& aIndexOf,
                           Projection proj) {
    auto a = twoBalls();
    ASSERT_TRUE(a);
    a->spacing = {1.5, 1.5, 1.5};
    auto b = MemVolume::make(bDims, [&](uint64_t x, uint64_t y, uint64_t z) {
        const auto i = aIndexOf(x, y, z);
        return a->data[a->layout.index(i[0], i[1], i[2])];
    });
    ASSERT_TRUE(b);
    b->spacing = a->spacing;
    VolumeView va = a->view();
    va.indexToWorld = m;
    FrameSpec spec;
    spec.width = 64;
    spec.height = 56;
    spec.camera.projection = proj;
    spec.camera.target = {24, 23, 22};
    spec.camera.eye = {85, -60, 70};
    spec.camera.up = {0, 0, 1};
    spec.camera.height = 60;
    spec.lights = {Light{LightType::kDirectional, Vec3(-1, 2, -3)}};
    spec.effects = effect::kPhong;
    spec.surfaces = {Surface{0.0, Vec3(0.9, 0.8, 0.7)}};
    auto render = [&](const MemVolume& v, const VolumeView& view, bool mapped) {
        auto ctx = FrameContext::create(spec, view);
        EXPECT_TRUE(ctx.ok()) << ctx.message();
        EXPECT_EQ(ctx->mapped(), mapped);
        auto acc = v.access();
        TileRenderer<volume::PointerAccess<float>> r(*ctx, acc);
        Framebuffer fb(spec.width, spec.height);
        for (int i = 0; i < ctx->numTiles(); ++i) r.render(ctx->tile(i), fb);
        return fb;
    };
    const Framebuffer fa = render(*a, va, true), fb = render(*b, b->view(), false);
    int hits = 0, differ = 0;
    for (int y = 0; y < spec.height; ++y)
        for (int x = 0; x < spec.width; ++x) {
            const Pixel &p = fa.at(x, y), &q = fb.at(x, y);
            if (p.hit() != q.hit()) {  // only where a ray grazes a silhouette within rounding
                ++differ;
                continue;
            }
            if (!p.hit()) continue;
            ++hits;
            EXPECT_NEAR(p.depth, q.depth, 1e-6) << "pixel " << x << "," << y;
            for (int c = 0; c < 3; ++c) {
                EXPECT_NEAR(p.rgb[c], q.rgb[c], 1e-4) << "pixel " << x << "," << y;
                EXPECT_NEAR(p.normal[c], q.normal[c], 1e-4) << "pixel " << x << "," << y;
            }
        }
    EXPECT_LE(differ, 2);
    EXPECT_GT(hits, 200);
}

TEST(WorldTransform, RotatedVolumeRendersAsTheSameDataResampled) {
    // A is 33 × 32 × 31 at spacing 1.5. i → +y, j → −x, k → +z (90° about z); origin x = 31·1.5
    // so the box starts at 0. B (32 × 33 × 31): B(x, y, z) = A(y, 31 − x, z).
    volume::WorldTransform m;
    m.m = {{{0, -1.5, 0, 31 * 1.5}, {1.5, 0, 0, 0}, {0, 0, 1.5, 0}}};
    ASSERT_GT(m.determinant(), 0);
    for (Projection proj : {Projection::kPerspective, Projection::kOrthographic})
        expectSameAsResampled(m, {32, 33, 31},
                              [](uint64_t x, uint64_t y, uint64_t z) {
                                  return std::array<uint64_t, 3>{y, 31 - x, z};
                              },
                              proj);
}

TEST(WorldTransform, FlippedVolumeRendersAsTheSameDataResampled) {
    // j reversed (a left-handed transform): world y = (31 − j)·1.5. B(x, y, z) = A(x, 31 − y, z).
    volume::WorldTransform m;
    m.m = {{{1.5, 0, 0, 0}, {0, -1.5, 0, 31 * 1.5}, {0, 0, 1.5, 0}}};
    ASSERT_LT(m.determinant(), 0);
    for (Projection proj : {Projection::kPerspective, Projection::kOrthographic})
        expectSameAsResampled(m, {33, 32, 31},
                              [](uint64_t x, uint64_t y, uint64_t z) {
                                  return std::array<uint64_t, 3>{x, 31 - y, z};
                              },
                              proj);
}

// The spacing-only transform maps nothing: the image is bit-identical to no transform at all.
TEST(WorldTransform, SpacingOnlyTransformChangesNothing) {
    auto vol = twoBalls();
    ASSERT_TRUE(vol);
    vol->spacing = {1, 1.5, 2};
    FrameSpec spec;
    spec.width = 48;
    spec.height = 40;
    spec.camera.eye = {60, -40, 70};
    spec.camera.target = {16, 24, 30};
    spec.camera.up = {0, 0, 1};
    spec.surfaces = {Surface{0.0, Vec3(0.8, 0.7, 0.6)}};
    auto render = [&](const VolumeView& v) {
        auto ctx = FrameContext::create(spec, v);
        EXPECT_TRUE(ctx.ok()) << ctx.message();
        EXPECT_FALSE(ctx->mapped());
        auto acc = vol->access();
        TileRenderer<volume::PointerAccess<float>> r(*ctx, acc);
        Framebuffer fb(spec.width, spec.height);
        for (int i = 0; i < ctx->numTiles(); ++i) r.render(ctx->tile(i), fb);
        return fb;
    };
    VolumeView plain = vol->view();
    VolumeView withT = plain;
    withT.indexToWorld = volume::WorldTransform::fromSpacing(vol->spacing);
    const Framebuffer a = render(plain), b = render(withT);
    int hits = 0;
    for (int y = 0; y < spec.height; ++y)
        for (int x = 0; x < spec.width; ++x) {
            ASSERT_EQ(std::memcmp(&a.at(x, y), &b.at(x, y), sizeof(Pixel)), 0);
            hits += a.at(x, y).hit();
        }
    EXPECT_GT(hits, 50);
}

TEST(WorldTransform, SingularTransformIsRefused) {
    auto vol = twoBalls();
    ASSERT_TRUE(vol);
    VolumeView view = vol->view();
    volume::WorldTransform t;
    t.m[1] = {1, 0, 0, 0};  // j parallel to i
    view.indexToWorld = t;
    auto ctx = FrameContext::create(FrameSpec{}, view);
    ASSERT_FALSE(ctx.ok());
    EXPECT_NE(ctx.message().find("index_to_world"), std::string::npos) << ctx.message();
}

}  // namespace
}  // namespace vmdsm::render
