// The packet path (packet.h): the 8-wide box test against the scalar one and against the
// traversal's own box clipping (a culled ray must be one the traversal rejects), and whole frames
// with packets on against the scalar path: bitwise the same pixels and counters, for every method,
// effect set, view, odd tile sizes (partial packets), cameras far, near, inside and grazing, and
// any thread count.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "render/packet.h"
#include "render/tile_renderer.h"
#include "test_volumes.h"

namespace vmdsm::render {
namespace {

using testing::MemVolume;
using volume::PointerAccess;

Vec3 unit(Vec3 v) { return v / std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z); }

// Rays that graze the box [0, hi] (faces, edges, corners), start inside or on it, run along axes,
// have subnormal, zero, huge or non-finite components.
std::vector<Ray> hostileRays(const Vec3& hi, std::mt19937_64& rng) {
    std::uniform_real_distribution<double> u(-1, 1);
    std::vector<Ray> rays;
    for (int k = 0; k < 4000; ++k) {
        Vec3 target(hi.x * (0.5 + 0.6 * u(rng)), hi.y * (0.5 + 0.6 * u(rng)),
                    hi.z * (0.5 + 0.6 * u(rng)));
        const int snap = k % 8;  // put the target exactly on a face, an edge or a corner
        for (int a = 0; a < 3; ++a)
            if (snap & (1 << a)) target[a] = u(rng) < 0 ? 0.0 : hi[a];
        const double dist = k % 5 == 0 ? 1e6 : k % 5 == 1 ? 0.0 : 3 * (hi.x + hi.y + hi.z) * (0.2 + std::abs(u(rng)));
        Vec3 dir = unit(Vec3(u(rng), u(rng), u(rng)));
        if (k % 7 == 0) dir = Vec3(0.0), dir[k % 3] = u(rng) < 0 ? -1 : 1;  // along an axis
        if (k % 11 == 0) dir[k % 3] = 1e-310;                                // subnormal
        rays.push_back(Ray{target - dir * dist, dir});
    }
    const double nan = std::nan(""), inf = std::numeric_limits<double>::infinity();
    rays.push_back(Ray{Vec3(nan, 0, 0), Vec3(0, 0, 1)});
    rays.push_back(Ray{Vec3(0, 0, -5), Vec3(inf, 0, 1)});
    rays.push_back(Ray{Vec3(1e308, 1e308, 1e308), unit(Vec3(-1, -1, -1))});
    rays.push_back(Ray{Vec3(1, 1, 1), Vec3(0.0)});
    return rays;
}

TEST(Packet, BoxTestAgreesWithTheScalarKernelAndNeverCullsARayTheTraversalTraces) {
    auto vol = MemVolume::make({13, 9, 17}, [](uint64_t x, uint64_t y, uint64_t z) {
        return float(x + 2 * y + 3 * z);
    });
    vol->spacing = {0.5, 1.25, 2.0};
    VolumeView view = vol->view();
    TraversalSetup setup = TraversalSetup::make(view, {}, Method::exact(), true);
    RenderCounters counters;
    TraversalScratch scratch;
    auto acc = vol->access();
    Traverser<PointerAccess<float>> trav(setup, acc, counters, scratch);
    PacketBox box;
    for (int a = 0; a < 3; ++a) {
        box.invSpacing[a] = setup.invSpacing[a];
        box.origin[a] = 0;
        box.hi[a] = double(view.dims()[a] - 1);
    }
    std::mt19937_64 rng(5);
    const Vec3 hiWorld(12 * 0.5, 8 * 1.25, 16 * 2.0);
    const std::vector<Ray> rays = hostileRays(hiWorld, rng);
    int culled = 0, traced = 0;
    for (size_t i = 0; i < rays.size(); i += kPacketWidth) {
        RayPacket p;
        p.n = int(std::min<size_t>(kPacketWidth, rays.size() - i));
        for (int l = 0; l < kPacketWidth; ++l) p.set(l, rays[i + size_t(l < p.n ? l : 0)]);
        const unsigned s = packetBoxMaskScalar(p, box);
        if (cpuHasAvx2Fma()) {
            ASSERT_EQ(packetBoxMaskAvx2(p, box), s) << "packet at ray " << i;
        }
        ASSERT_EQ(s >> p.n, 0u);
        for (int l = 0; l < p.n; ++l) {
            // MIP's maximum is nullopt exactly when the traversal rejects the ray at the box.
            const bool reaches = trav.maximum(rays[i + size_t(l)]).has_value();
            if (!(s & (1u << l))) {
                ASSERT_FALSE(reaches) << "ray " << i + size_t(l) << " culled but traced";
                ++culled;
            } else {
                traced += reaches;
            }
        }
    }
    EXPECT_GT(culled, 200);  // both outcomes are exercised
    EXPECT_GT(traced, 500);
    if (!cpuHasAvx2Fma()) GTEST_SKIP() << "no AVX2+FMA on this CPU: only the scalar kernel ran";
}

Result<FrameStats> renderWith(const FrameContext& ctx, const MemVolume& vol, unsigned threads,
                              Framebuffer& fb) {
    RenderThreadPool pool("ptest");
    if (Status st = pool.start(threads); !st.ok()) return st.error();
    return renderFrame<PointerAccess<float>>(pool, ctx, [&](unsigned) { return vol.access(); }, fb);
}

TEST(Packet, PacketsGiveBitwiseTheScalarImage) {
    std::mt19937_64 rng(8);
    std::uniform_real_distribution<double> u(0, 1);
    int hits = 0;
    for (int k = 0; k < 36; ++k) {
        const volume::Dims3 dims{2 + rng() % 20, 2 + rng() % 20, 2 + rng() % 20};
        const int kind = k % 3;
        auto vol = MemVolume::make(dims, [&](uint64_t x, uint64_t y, uint64_t z) {
            if (kind == 0) return float(rng() % 4);
            if (kind == 1) return float(double(x) + 0.5 * double(y) - 0.25 * double(z));
            const double dx = double(x) - dims[0] / 2.0, dy = double(y) - dims[1] / 2.0,
                         dz = double(z) - dims[2] / 2.0;
            return float(6 - std::sqrt(dx * dx + dy * dy + dz * dz));
        }, volume::MacrocellParams{uint32_t(1 + rng() % 8), 2});
        FrameSpec spec;
        spec.width = 37;
        spec.height = 29;
        spec.tileSize = k % 2 ? 7 : 16;
        spec.surfaces = {Surface{1.5, Vec3(1.0)}, Surface{0.5, Vec3(0.5)}};
        spec.effects = k % 4 == 0 ? effect::kAllSurface : k % 4 == 1 ? effect::kShadows : 0;
        const Vec3 c(dims[0] / 2.0, dims[1] / 2.0, dims[2] / 2.0);
        const double dist = k % 4 == 0 ? 1e5 : k % 4 == 1 ? 0.3 : 2.0 * double(dims[0] + dims[1]);
        spec.camera.eye = c + unit(Vec3(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5)) * dist;
        spec.camera.target = c;
        spec.camera.up = {0.1, 0.2, 1};
        spec.camera.fovDeg = k % 4 == 0 ? 0.02 : 70;
        if (k % 6 == 5) {  // orthographic, looking along an axis: rays on the box's faces
            spec.camera.projection = Projection::kOrthographic;
            spec.camera.eye = c - Vec3(0, 0, 3.0 * double(dims[2]));
            spec.camera.up = {0, 1, 0};
            spec.camera.height = double(dims[1] - 1);
        }
        const Method methods[] = {Method::exact(), Method::exactFloat(), Method::linear(),
                                  Method::neubauer(2), Method::sampled(0.7), Method::reference()};
        spec.method = methods[k % 6];
        spec.view = k % 5 == 0 ? View::kTilesBricks : k % 5 == 1 ? View::kNormal : View::kShaded;
        auto scalar = FrameContext::create(spec, vol->view());
        ASSERT_TRUE(scalar.ok()) << scalar.message();
        spec.packets = true;
        auto packets = FrameContext::create(spec, vol->view());
        ASSERT_TRUE(packets.ok()) << packets.message();
        Framebuffer a(spec.width, spec.height), b(spec.width, spec.height);
        auto sa = renderWith(*scalar, *vol, 1, a);
        ASSERT_TRUE(sa.ok()) << sa.message();
        for (unsigned threads : {1u, 2u, 3u}) {
            auto sb = renderWith(*packets, *vol, threads, b);
            ASSERT_TRUE(sb.ok()) << sb.message();
            ASSERT_TRUE(b.identical(a)) << "case " << k << ", " << threads << " threads, "
                                        << spec.method.name();
            EXPECT_EQ(sb->counters, sa->counters) << "case " << k;
        }
        hits += int(sa->counters.hits);
    }
    EXPECT_GT(hits, 2000);  // the frames are not all background
}

}  // namespace
}  // namespace vmdsm::render
