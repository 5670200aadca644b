// ProceduralVolume (volume/procedural.h), its complexity measures (volume/iso_complexity.h) and
// generateDataset (volume/generate.h): determinism, padding, bulk = point evaluation, the exact
// answers of sphere, torus and Marschner–Lobb, the timestep behaviour of rm, and files that read
// back with the same voxels.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <numbers>
#include <random>
#include <thread>
#include <vector>

#include "import_test_util.h"
#include "volume/bricked_volume.h"
#include "volume/generate.h"
#include "volume/iso_complexity.h"
#include "volume/procedural.h"

namespace vmdsm::volume {
namespace {

namespace fs = std::filesystem;

// One directory for this file's tests, removed with everything in it when the program exits.
fs::path tempDir() {
    static const testutil::TempDir dir;
    return dir.path();
}

std::unique_ptr<ProceduralVolume> make(GenSpec s) {
    auto v = ProceduralVolume::create(s);
    EXPECT_TRUE(v.ok()) << v.message();
    return v.ok() ? std::move(v).value() : nullptr;
}

GenSpec spec(const std::string& kind, Dims3 dims, VoxelType t = VoxelType::kUint8, int timestep = 270) {
    GenSpec s;
    s.kind = kind;
    s.dims = dims;
    s.type = t;
    s.timestep = timestep;
    return s;
}

// Every brick, in brick-number order, with `threads` threads taking bricks in `order`.
std::vector<uint8_t> fillAll(const ProceduralVolume& v, unsigned threads,
                             const std::vector<uint64_t>& order) {
    const BrickLayout& l = v.layout();
    std::vector<uint8_t> out(l.totalBytes(), 0xAB);
    std::atomic<size_t> next{0};
    auto work = [&] {
        for (size_t i; (i = next.fetch_add(1)) < order.size();)
            v.fillBrick(order[i], out.data() + order[i] * l.bytesPerBrick());
    };
    std::vector<std::thread> pool;
    for (unsigned t = 1; t < threads; ++t) pool.emplace_back(work);
    work();
    for (auto& t : pool) t.join();
    return out;
}

std::vector<uint64_t> iota(uint64_t n) {
    std::vector<uint64_t> o(n);
    for (uint64_t i = 0; i < n; ++i) o[i] = i;
    return o;
}

double stored(const BrickLayout& l, const std::vector<uint8_t>& data, uint64_t x, uint64_t y,
              uint64_t z) {
    return dispatchVoxel(l.voxelType(), [&](auto tag) {
        using T = decltype(tag);
        T v;
        std::memcpy(&v, data.data() + l.byteOffset(x, y, z), sizeof(T));
        return double(v);
    });
}

const char* const kKinds[] = {"rm", "sphere", "torus", "marschner-lobb"};

// Checksums of rm 48³ uint8, seed 1, timesteps 270 and 135 (RmDependsOnTheSeed...): pin the
// formula, including its time dependence.
constexpr uint64_t kRmChecksum270 = 10684453694104582790ULL;
constexpr uint64_t kRmChecksum135 = 13606740886395187466ULL;

TEST(Procedural, IdenticalBricksForAnyThreadCountAndOrder) {
    for (const char* kind : kKinds) {
        SCOPED_TRACE(kind);
        auto v = make(spec(kind, {70, 45, 33}));
        ASSERT_TRUE(v);
        const uint64_t n = v->layout().numBricks();
        const auto ref = fillAll(*v, 1, iota(n));
        std::vector<uint64_t> shuffled = iota(n);
        std::mt19937 rng(7);
        std::shuffle(shuffled.begin(), shuffled.end(), rng);
        EXPECT_EQ(fillAll(*v, 4, shuffled), ref);
        std::vector<uint64_t> reversed = iota(n);
        std::reverse(reversed.begin(), reversed.end());
        EXPECT_EQ(fillAll(*v, 3, reversed), ref);
        // A second, independent instance (no hidden state shared or carried between calls).
        auto w = make(v->spec());
        EXPECT_EQ(fillAll(*w, 2, iota(n)), ref);
    }
}

TEST(Procedural, PaddingRepeatsTheNearestEdgeVoxel) {
    for (const char* kind : kKinds) {
        SCOPED_TRACE(kind);
        const Dims3 d{37, 33, 50};
        auto v = make(spec(kind, d, VoxelType::kUint16));
        ASSERT_TRUE(v);
        const BrickLayout& l = v->layout();
        const auto data = fillAll(*v, 2, iota(l.numBricks()));
        const Dims3 p = l.paddedDims();
        for (uint64_t x = 0; x < p[0]; ++x)
            for (uint64_t y = 0; y < p[1]; ++y)
                for (uint64_t z = 0; z < p[2]; ++z) {
                    if (x < d[0] && y < d[1] && z < d[2]) continue;
                    const uint64_t cx = std::min(x, d[0] - 1), cy = std::min(y, d[1] - 1),
                                   cz = std::min(z, d[2] - 1);
                    ASSERT_EQ(stored(l, data, x, y, z), stored(l, data, cx, cy, cz))
                        << x << "," << y << "," << z;
                    ASSERT_EQ(v->voxel(x, y, z), v->voxel(cx, cy, cz));
                }
    }
}

TEST(Procedural, StoredVoxelIsTheQuantisedFieldAtTheVoxel) {
    const VoxelType types[] = {VoxelType::kUint8, VoxelType::kUint16, VoxelType::kInt16,
                               VoxelType::kFloat32};
    const BrickShape shapes[] = {{}, {2, 2, 2}, {4, 2, 1}};
    for (const char* kind : kKinds)
        for (VoxelType t : types)
            for (const BrickShape& shape : shapes) {
                SCOPED_TRACE(std::string(kind) + " " + std::string(voxelTypeName(t)) + " edge " +
                             std::to_string(shape.edge()));
                GenSpec s = spec(kind, {29, 41, 35}, t, 200);
                s.shape = shape;
                auto v = make(s);
                ASSERT_TRUE(v);
                const BrickLayout& l = v->layout();
                const auto data = fillAll(*v, 2, iota(l.numBricks()));
                for (uint64_t x = 0; x < s.dims[0]; ++x)
                    for (uint64_t y = 0; y < s.dims[1]; ++y)
                        for (uint64_t z = 0; z < s.dims[2]; ++z) {
                            const double q = v->quantise(v->field(double(x), double(y), double(z)));
                            ASSERT_EQ(stored(l, data, x, y, z), q) << x << "," << y << "," << z;
                            ASSERT_EQ(v->voxel(x, y, z), q);
                        }
            }
}

TEST(Procedural, QuantisationRoundsAndClampsToTheType) {
    auto u8 = make(spec("sphere", {8, 8, 8}, VoxelType::kUint8));
    EXPECT_EQ(u8->quantise(127.5), 128);
    EXPECT_EQ(u8->quantise(127.49), 127);
    EXPECT_EQ(u8->quantise(-3), 0);
    EXPECT_EQ(u8->quantise(300), 255);
    auto i16 = make(spec("sphere", {8, 8, 8}, VoxelType::kInt16));
    EXPECT_EQ(i16->quantise(-40000), -32768);
    EXPECT_EQ(i16->quantise(-2.5), -2);
    auto f = make(spec("sphere", {8, 8, 8}, VoxelType::kFloat32));
    EXPECT_EQ(f->quantise(0.1), double(0.1f));
}

TEST(Procedural, SphereValuesAtKnownPoints) {
    // 65³: centre 32, default radius 0.375·64 = 24; uint8: 128 + 4·(24 − |p − c|).
    auto v = make(spec("sphere", {65, 65, 65}));
    ASSERT_TRUE(v);
    EXPECT_DOUBLE_EQ(*v->spec().radius, 24.0);
    EXPECT_DOUBLE_EQ(v->field(32, 32, 32), 128 + 4 * 24);
    EXPECT_DOUBLE_EQ(v->field(56, 32, 32), 128);  // on the surface
    EXPECT_DOUBLE_EQ(v->field(32, 8, 32), 128);
    EXPECT_DOUBLE_EQ(v->field(32, 32 + 30, 32), 128 - 4 * 6);
    EXPECT_DOUBLE_EQ(v->field(32 + 3, 32 + 4, 32), 128 + 4 * 19);
    EXPECT_EQ(v->voxel(0, 0, 0), std::floor(128 + 4 * (24 - std::sqrt(3.0) * 32) + 0.5));
    EXPECT_EQ(v->defaultIsovalue(), 128);
    // float32, given radius: value = R − |p − c|, so isovalue v is the sphere of radius R − v,
    // and along an axis through the centre linear interpolation finds it exactly.
    GenSpec s = spec("sphere", {40, 50, 60}, VoxelType::kFloat32);
    s.radius = 15.25;
    auto f = make(s);
    ASSERT_TRUE(f);
    EXPECT_DOUBLE_EQ(f->field(19.5, 24.5, 29.5), 15.25);
    for (double iso : {0.0, 2.5, -3.0}) {
        const double r = 15.25 - iso;  // the radius this isovalue selects
        // Along the line through the centre parallel to y the field is linear on each side.
        const double y0 = std::floor(24.5 + r), y1 = y0 + 1;
        const double a = f->field(19.5, y0, 29.5), b = f->field(19.5, y1, 29.5);
        const double t = (a - iso) / (a - b);
        EXPECT_NEAR(double(y0) + t - 24.5, r, 1e-9);
    }
}

TEST(Procedural, TorusValuesAtKnownPoints) {
    // 101³: centre 50, R = 0.3·100 = 30, r = 0.1·100 = 10; float32: value = r − d.
    auto v = make(spec("torus", {101, 101, 101}, VoxelType::kFloat32));
    ASSERT_TRUE(v);
    EXPECT_DOUBLE_EQ(*v->spec().radius, 30.0);
    EXPECT_DOUBLE_EQ(*v->spec().minorRadius, 10.0);
    EXPECT_DOUBLE_EQ(v->field(80, 50, 50), 10);       // on the core circle
    EXPECT_DOUBLE_EQ(v->field(50, 20, 50), 10);
    EXPECT_DOUBLE_EQ(v->field(90, 50, 50), 0);        // on the surface, outside
    EXPECT_DOUBLE_EQ(v->field(70, 50, 50), 0);        // on the surface, hole side
    EXPECT_DOUBLE_EQ(v->field(80, 50, 60), 0);        // on the surface, above the circle
    EXPECT_DOUBLE_EQ(v->field(50, 50, 50), 10 - 30);  // the centre of the hole
    EXPECT_NEAR(v->field(50 + 24, 50 + 18, 50 + 4), 10 - 4, 1e-12);  // |(24,18)| = 30
    // uint8: 128 + 4·(r − d).
    auto u = make(spec("torus", {101, 101, 101}));
    EXPECT_DOUBLE_EQ(u->field(80, 50, 50), 128 + 40);
    EXPECT_EQ(u->voxel(90, 50, 50), 128);
    EXPECT_EQ(u->voxel(50, 50, 50), 128 - 80);
}

double mlReference(double x, double y, double z) {
    const double fM = 6, alpha = 0.25, pi = std::numbers::pi;
    const double r = std::sqrt(x * x + y * y);
    const double rho_r = std::cos(2 * pi * fM * std::cos(pi * r / 2));
    return (1 - std::sin(pi * z / 2) + alpha * (1 + rho_r)) / (2 * (1 + alpha));
}

TEST(Procedural, MarschnerLobbAtKnownPoints) {
    // The classic 41³ sampling of [−1, 1]³: voxel i at −1 + i/20.
    auto v = make(spec("ml", {41, 41, 41}, VoxelType::kFloat32));
    ASSERT_TRUE(v);
    EXPECT_EQ(v->spec().kind, "marschner-lobb");
    EXPECT_NEAR(v->field(20, 20, 20), 0.6, 1e-12);  // origin: (1 + 0.25·2) / 2.5
    EXPECT_NEAR(v->field(20, 20, 40), 0.2, 1e-12);  // z = +1
    EXPECT_NEAR(v->field(20, 20, 0), 1.0, 1e-12);   // z = −1
    EXPECT_NEAR(v->field(40, 20, 20), 0.6, 1e-12);  // r = 1: cos(π/2) = 0, ρ_r = 1
    for (uint64_t i = 0; i < 41; i += 5)
        for (uint64_t j = 0; j < 41; j += 3)
            for (uint64_t k = 0; k < 41; k += 7) {
                const double ref = mlReference(-1 + i / 20.0, -1 + j / 20.0, -1 + k / 20.0);
                EXPECT_NEAR(v->field(double(i), double(j), double(k)), ref, 1e-12);
                EXPECT_EQ(v->voxel(i, j, k), double(float(v->field(double(i), double(j), double(k)))));
            }
    // Any resolution; integer types are scaled to their range.
    auto u = make(spec("ml", {64, 17, 100}, VoxelType::kUint8));
    ASSERT_TRUE(u);
    const double x = -1 + 2 * 10 / 63.0, y = -1 + 2 * 16 / 16.0, z = -1 + 2 * 33 / 99.0;
    EXPECT_NEAR(u->field(10, 16, 33), 255 * mlReference(x, y, z), 1e-9);
    EXPECT_EQ(u->voxel(10, 16, 33), std::floor(255 * mlReference(x, y, z) + 0.5));
    EXPECT_DOUBLE_EQ(u->defaultIsovalue(), 127.5);
}

IsoComplexity measure(const ProceduralVolume& v, uint32_t rays = 64) {
    const BrickLayout& l = v.layout();
    const auto data = fillAll(v, 2, iota(l.numBricks()));
    const MacrocellGrid g = MacrocellGrid::build(l, data.data(), {}, 2);
    ComplexityOptions o;
    o.isovalue = v.defaultIsovalue();
    o.threads = 2;
    o.raysPerSide = rays;
    return measureIsoComplexity(l, data.data(), g, o);
}

TEST(Procedural, RmAtTimestepZeroIsNearPlanar) {
    auto v = make(spec("rm", {96, 96, 96}, VoxelType::kUint8, 0));
    ASSERT_TRUE(v);
    // Low on one side, high on the other: 0.1 and 0.9 of the range.
    for (uint64_t y = 0; y < 96; y += 19)
        for (uint64_t z = 0; z < 96; z += 23) {
            EXPECT_EQ(v->voxel(0, y, z), 26);
            EXPECT_EQ(v->voxel(95, y, z), 230);
        }
    const IsoComplexity c = measure(*v);
    EXPECT_NEAR(c.crossingsPerColumn(), 1.0, 0.01);
    EXPECT_NEAR(double(c.crossingCells) / double(c.columns), 1.0, 0.1);
    EXPECT_GT(c.raysHit, c.rays / 4);
}

TEST(Procedural, RmComplexityGrowsWithTheTimestep) {
    // 128³: like the 256³ … 1920×2048×2048 sizes of the calibration, the t = 0 plane lies on a
    // level-3 brick boundary (docs/generators.md explains why that matters for the ray proxy).
    std::vector<IsoComplexity> cs;
    for (int t : {0, 45, 90, 135, 180, 225, 270}) {
        auto v = make(spec("rm", {128, 128, 128}, VoxelType::kUint8, t));
        ASSERT_TRUE(v);
        cs.push_back(measure(*v));
    }
    for (size_t i = 1; i < cs.size(); ++i) {
        SCOPED_TRACE(i);
        EXPECT_GT(cs[i].crossingCells, cs[i - 1].crossingCells);
        EXPECT_GE(cs[i].activeMacrocells, cs[i - 1].activeMacrocells);
        EXPECT_GE(cs[i].surfaceBricks, cs[i - 1].surfaceBricks);
        EXPECT_GE(cs[i].crossingsPerColumn(), cs[i - 1].crossingsPerColumn());
        EXPECT_GT(cs[i].accessesPerRay(), cs[i - 1].accessesPerRay());
    }
    EXPECT_GT(cs.back().crossingCells, 4 * cs.front().crossingCells);
    EXPECT_GT(cs.back().crossingsPerColumn(), 1.5);
    // Calibrated (docs/generators.md) to the paper's ~2.4× growth in brick accesses, 0 → 270.
    const double growth = cs.back().accessesPerRay() / cs.front().accessesPerRay();
    EXPECT_GT(growth, 1.8);
    EXPECT_LT(growth, 3.2);
}

TEST(Procedural, RmDependsOnTheSeedAndIsStableAcrossInstances) {
    GenSpec s = spec("rm", {48, 48, 48});
    auto a = make(s);
    s.seed = 2;
    auto b = make(s);
    const auto da = fillAll(*a, 1, iota(a->layout().numBricks()));
    EXPECT_NE(da, fillAll(*b, 1, iota(b->layout().numBricks())));
    // Regression anchor: a change to the formula must bump kGeneratorVersion.
    EXPECT_EQ(kGeneratorVersion, 2);
    for (int t : {270, 135}) {
        auto c = make(spec("rm", {48, 48, 48}, VoxelType::kUint8, t));
        uint64_t sum = 0;
        for (uint64_t x = 0; x < 48; ++x)
            for (uint64_t y = 0; y < 48; ++y)
                for (uint64_t z = 0; z < 48; ++z) sum = sum * 31 + uint64_t(c->voxel(x, y, z));
        EXPECT_EQ(sum, t == 270 ? kRmChecksum270 : kRmChecksum135) << "timestep " << t;
    }
}

TEST(Procedural, SpecJsonRoundTripsAndProvenanceRecreatesTheVolume) {
    GenSpec s = spec("torus", {33, 20, 17}, VoxelType::kInt16);
    s.radius = 7.5;
    s.shape = {2, 4, 2};
    auto v = make(s);
    ASSERT_TRUE(v);
    const nlohmann::json p = v->provenance();
    EXPECT_EQ(p["kind"], "torus");
    EXPECT_EQ(p["generator_version"], kGeneratorVersion);
    EXPECT_EQ(p["radius"], 7.5);
    EXPECT_TRUE(p.contains("minor_radius") && p.contains("scale") && p.contains("offset"));
    auto back = GenSpec::fromJson(p);
    ASSERT_TRUE(back.ok()) << back.message();
    auto w = make(*back);
    ASSERT_TRUE(w);
    EXPECT_EQ(fillAll(*w, 1, iota(w->layout().numBricks())),
              fillAll(*v, 1, iota(v->layout().numBricks())));
    for (const char* kind : kKinds) {
        GenSpec k = spec(kind, {9, 10, 11}, VoxelType::kUint16, 90);
        k.seed = 12345678901234ULL;
        auto r = GenSpec::fromJson(k.toJson());
        ASSERT_TRUE(r.ok()) << r.message();
        EXPECT_EQ(r->toJson(), k.toJson());
    }
}

TEST(Procedural, BadSpecsAreRejectedWithTheReason) {
    auto msg = [](GenSpec s) {
        auto v = ProceduralVolume::create(s);
        EXPECT_FALSE(v.ok());
        return v.ok() ? std::string() : v.message();
    };
    EXPECT_NE(msg(spec("cube", {8, 8, 8})).find("unknown procedural kind 'cube'"), std::string::npos);
    EXPECT_NE(msg(spec("rm", {8, 8, 8}, VoxelType::kUint8, 271)).find("timestep 271 outside 0..270"),
              std::string::npos);
    EXPECT_NE(msg(spec("rm", {8, 8, 8}, VoxelType::kUint8, -1)).find("timestep -1"), std::string::npos);
    EXPECT_NE(msg(spec("rm", {0, 8, 8})).find("dimension x is 0"), std::string::npos);
    EXPECT_NE(msg(spec("rm", {uint64_t(1) << 30, 8, 8})).find("exceeds the limit"), std::string::npos);
    EXPECT_NE(msg(spec("rm", {1u << 20, 1u << 20, 1u << 20})).find("exceeds the limit"),
              std::string::npos);
    GenSpec neg = spec("sphere", {8, 8, 8});
    neg.radius = -1;
    EXPECT_NE(msg(neg).find("radius"), std::string::npos);
    GenSpec zero = spec("torus", {8, 8, 8});
    zero.scale = 0;
    EXPECT_NE(msg(zero).find("scale"), std::string::npos);
    auto j = GenSpec::fromJson(nlohmann::json{{"kind", "rm"}, {"dims", {1, 2}}}, "x.vmdsm");
    ASSERT_FALSE(j.ok());
    EXPECT_NE(j.message().find("x.vmdsm: 'dims'"), std::string::npos) << j.message();
    j = GenSpec::fromJson(nlohmann::json{{"kind", "rm"}, {"dims", {4, -4, 4}}}, "x.vmdsm");
    ASSERT_FALSE(j.ok());
    EXPECT_NE(j.message().find("x.vmdsm: 'dims'"), std::string::npos) << j.message();
    j = GenSpec::fromJson(nlohmann::json{{"kind", "rm"}, {"dims", {4, 4, 4}}, {"timestep", 300}});
    ASSERT_FALSE(j.ok());
    EXPECT_NE(j.message().find("'timestep' 300 outside 0..270"), std::string::npos) << j.message();
    j = GenSpec::fromJson(nlohmann::json{{"kind", "rm"}, {"dims", {4, 4, 4}}, {"brick_levels", {4, 0, 2}}});
    ASSERT_FALSE(j.ok());
    EXPECT_NE(j.message().find("'brick_levels'"), std::string::npos) << j.message();
    j = GenSpec::fromJson(nlohmann::json{{"kind", "rm"}, {"dims", {4, 4, 4}}, {"seed", "abc"}});
    ASSERT_FALSE(j.ok());
    EXPECT_NE(j.message().find("'seed'"), std::string::npos) << j.message();
}

TEST(Procedural, GeneratedFileReadsBackWithTheSameVoxels) {
    const std::string path = (tempDir() / "gen.vmdsm").string();
    for (const char* kind : kKinds) {
        SCOPED_TRACE(kind);
        auto v = make(spec(kind, {45, 70, 33}, VoxelType::kUint8, 135));
        ASSERT_TRUE(v);
        GenerateOptions o;
        o.threads = 3;
        o.extraProvenance = {{"command", "test"}};
        uint64_t calls = 0;
        o.progress = [&](const char*, uint64_t, uint64_t) { ++calls; };
        auto h = generateDataset(*v, path, o);
        ASSERT_TRUE(h.ok()) << h.message();
        EXPECT_GE(calls, 2u);
        auto f = BrickedVolume::open(path);
        ASSERT_TRUE(f.ok()) << f.message();
        EXPECT_EQ(f->header().dims, v->layout().dims());
        EXPECT_EQ(f->header().provenance["command"], "test");
        auto again = GenSpec::fromJson(f->header().provenance, path);
        ASSERT_TRUE(again.ok()) << again.message();
        EXPECT_EQ(again->toJson(), v->spec().toJson());
        double lo = 1e300, hi = -1e300;
        for (uint64_t x = 0; x < 45; ++x)
            for (uint64_t y = 0; y < 70; ++y)
                for (uint64_t z = 0; z < 33; ++z) {
                    const double e = v->voxel(x, y, z);
                    ASSERT_EQ(f->voxel(x, y, z), e) << x << "," << y << "," << z;
                    lo = std::min(lo, e);
                    hi = std::max(hi, e);
                }
        EXPECT_EQ(f->header().valueMin, lo);
        EXPECT_EQ(f->header().valueMax, hi);
        // The whole data section, padding included, is what fillBrick produces.
        const auto bricks = fillAll(*v, 1, iota(v->layout().numBricks()));
        EXPECT_EQ(std::memcmp(f->data(), bricks.data(), bricks.size()), 0);
    }
    auto bad = generateDataset(*make(spec("sphere", {8, 8, 8})),
                               (tempDir() / "no/such/dir/x.vmdsm").string(), {});
    ASSERT_FALSE(bad.ok());
    EXPECT_NE(bad.message().find("does not exist"), std::string::npos) << bad.message();
}

// A plane normal to x: value = x, isovalue between two voxel layers.
struct Plane {
    BrickLayout layout;
    std::vector<float> data;
    MacrocellGrid grid;
    explicit Plane(uint64_t n)
        : layout(*BrickLayout::create({n, n, n}, VoxelType::kFloat32)), data(layout.totalVoxels()) {
        for (uint64_t x = 0; x < n; ++x)
            for (uint64_t y = 0; y < n; ++y)
                for (uint64_t z = 0; z < n; ++z) data[layout.index(x, y, z)] = float(x);
        grid = MacrocellGrid::build(layout, data.data(), {}, 1);
    }
    IsoComplexity measure(double iso, std::array<double, 3> dir) const {
        ComplexityOptions o;
        o.isovalue = iso;
        o.raysPerSide = 32;
        o.direction = dir;
        o.threads = 2;
        return measureIsoComplexity(layout, data.data(), grid, o);
    }
};

TEST(IsoComplexity, PlaneCountsAreExact) {
    const Plane p(32);  // one level-3 brick
    const IsoComplexity c = p.measure(15.5, {-1, 0, 0});
    EXPECT_EQ(c.columns, 32u * 32u);
    EXPECT_EQ(c.columnCrossings, 32u * 32u);
    EXPECT_DOUBLE_EQ(c.crossingsPerColumn(), 1.0);
    EXPECT_EQ(c.cells, 31u * 31u * 31u);
    EXPECT_EQ(c.crossingCells, 31u * 31u);
    EXPECT_EQ(c.surfaceBricks, 1u);
    // Bottom macrocells along x cover voxels [8i, 8i + 8]: only i = 1 holds 15 and 16.
    EXPECT_EQ(c.macrocells, 4u * 4u * 4u);
    EXPECT_EQ(c.activeMacrocells, 4u * 4u);
    EXPECT_EQ(c.rays, 32u * 32u);
    EXPECT_EQ(c.raysHit, c.rays);
    EXPECT_EQ(c.rayActiveMacrocells, c.rays);
    EXPECT_DOUBLE_EQ(c.accessesPerRay(), 1.0);

    // 64³ with the plane on the brick boundary x = 31 | 32: the crossing cells touch both
    // brick layers, so does every ray's segment; an oblique view still hits everywhere.
    const Plane q(64);
    const IsoComplexity d = q.measure(31.5, {-1, 0, 0});
    EXPECT_EQ(d.surfaceBricks, 8u);
    EXPECT_EQ(d.raysHit, d.rays);
    EXPECT_GE(d.accessesPerRay(), 2.0);
    EXPECT_LE(d.accessesPerRay(), 8.0);
    const IsoComplexity e = q.measure(31.5, {-0.8, 0.45, 0.4});
    EXPECT_GT(e.raysHit, 0u);
    EXPECT_GE(e.accessesPerRay(), d.accessesPerRay() * e.raysHit / double(e.rays));
    // An isovalue outside the data: nothing crosses, nothing is active, no ray hits.
    const IsoComplexity none = q.measure(100, {-1, 0, 0});
    EXPECT_EQ(none.crossingCells, 0u);
    EXPECT_EQ(none.activeMacrocells, 0u);
    EXPECT_EQ(none.raysHit, 0u);
    EXPECT_EQ(none.rayBrickAccesses, 0u);
}

}  // namespace
}  // namespace vmdsm::volume
