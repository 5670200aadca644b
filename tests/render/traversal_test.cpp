// Whole-ray traversal on in-memory volumes with exact answers: fields that trilinear
// interpolation reproduces exactly (planes, products), the tie rule on vertices, faces and whole
// cells at the isovalue, rays exactly along axes, diagonals, through vertices, edges and faces,
// watertightness under sub-pixel jitter, extreme cameras, the far corner of a 1920×2048×2048
// volume, 1×1×1 and 2×2×2 volumes, macrocells against the flat walk, Access Many against lazy.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "oracle.h"
#include "render/traversal.h"
#include "test_volumes.h"

namespace vmdsm::render {
namespace {

using testing::LD;
using testing::MemVolume;
using testing::ProceduralAccess;
using volume::Dims3;
using volume::MacrocellParams;
using volume::PointerAccess;

constexpr double kInf = std::numeric_limits<double>::infinity();

template <class A>
struct Tracer {
    TraversalSetup setup;
    RenderCounters counters;
    TraversalScratch scratch;
    A access;
    Traverser<A> trav;
    Tracer(const VolumeView& v, std::vector<double> iso, A acc, Method m = {}, bool macro = true)
        : setup(TraversalSetup::make(v, iso, m, macro)),
          access(std::move(acc)),
          trav(setup, access, counters, scratch) {
        scratch.reserve(setup.batchCapacity);
    }
    std::vector<Crossing> all(const Ray& r, double tmax = kInf) {
        std::vector<Crossing> out;
        trav.crossings(r, 0.0, tmax, [&](const Crossing& c) {
            out.push_back(c);
            return out.size() < 64;
        });
        return out;
    }
    std::optional<Crossing> first(const Ray& r) { return trav.first(r); }
};

Vec3 normalize(Vec3 v) { return v / std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z); }
double dot(const Vec3& a, const Vec3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }

// f = n·x + b, reproduced exactly by trilinear interpolation.
struct Plane {
    Vec3 n;
    double b;
    float operator()(uint64_t x, uint64_t y, uint64_t z) const {
        return float(n.x * double(x) + n.y * double(y) + n.z * double(z) + b);
    }
};

// Where the ray crosses the plane f = iso inside the box [lo, hi]³, with the tie rule's start.
std::optional<double> planeHit(const Plane& p, double iso, const Ray& r, Vec3 lo, Vec3 hi) {
    double t0 = 0, t1 = kInf;
    for (int a = 0; a < 3; ++a) {
        if (r.dir[a] == 0) {
            if (r.origin[a] < lo[a] || r.origin[a] > hi[a]) return std::nullopt;
            continue;
        }
        double ta = (lo[a] - r.origin[a]) / r.dir[a], tb = (hi[a] - r.origin[a]) / r.dir[a];
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
    }
    if (t0 > t1) return std::nullopt;
    const double f0 = dot(p.n, r.at(t0)) + p.b - iso, slope = dot(p.n, r.dir);
    const bool inside = f0 >= 0;
    if (slope == 0) return std::nullopt;
    if (inside == (slope > 0)) return std::nullopt;  // moving away from the isovalue
    const double t = t0 - f0 / slope;  // starting on f = iso and leaving: right at t0
    if (t < t0 || t > t1) return std::nullopt;
    return t;
}

TEST(Traversal, PlanesMatchTheAnalyticAnswerForEveryMethod) {
    const Plane pl{{0.75, -0.5, 1.25}, 5.0};  // voxel values exact in float
    auto vol = MemVolume::make({40, 33, 27}, pl, MacrocellParams{4, 2});
    const Vec3 lo(0.0), hi(39, 32, 26);
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> u(-1, 1);
    for (Method m : {Method::exact(), Method::exactFloat(), Method::reference(), Method::linear(),
                     Method::neubauer(2), Method::sampled(0.5)}) {
        Tracer<PointerAccess<float>> tr(vol->view(), {20.0}, vol->access(), m);
        int hits = 0;
        for (int k = 0; k < 2000; ++k) {
            const Vec3 target(20 + 15 * u(rng), 16 + 12 * u(rng), 13 + 10 * u(rng));
            const Vec3 eye = target + normalize(Vec3(u(rng), u(rng), u(rng))) * 80.0;
            const Ray r{eye, normalize(target - eye)};
            auto ref = planeHit(pl, 20.0, r, lo, hi);
            auto got = tr.first(r);
            ASSERT_EQ(ref.has_value(), got.has_value())
                << m.name() << " ray " << k << " ref " << (ref ? *ref : -1) << " o " << eye.x << ","
                << eye.y << "," << eye.z << " d " << r.dir.x << "," << r.dir.y << "," << r.dir.z;
            if (!ref) continue;
            ++hits;
            const double tol = m.kind == MethodKind::kExactFloat ? 2e-4 : 1e-9;
            ASSERT_NEAR(got->t, *ref, tol) << m.name();
            // Normal: -n/|n| (the field grows along n).
            const Vec3 nn = -normalize(pl.n);
            ASSERT_NEAR(dot(got->normal, nn), 1.0, 1e-6) << m.name();
        }
        EXPECT_GT(hits, 500) << m.name();
    }
}

TEST(Traversal, TrilinearProductFieldMatchesTheOracleAlongWholeRays) {
    // f = (x - 7.5)(y - 6.3)(z - 8.1)/40: a trilinear polynomial, reproduced exactly, with
    // several crossings per ray through saddle regions.
    auto f = [](LD x, LD y, LD z) { return (x - 7.5L) * (y - 6.3L) * (z - 8.1L) / 40; };
    auto vol = MemVolume::make({16, 14, 17}, [&](uint64_t x, uint64_t y, uint64_t z) {
        return float(f(x, y, z));
    }, MacrocellParams{3, 2});
    std::mt19937_64 rng(12);
    std::uniform_real_distribution<double> u(-1, 1);
    Tracer<PointerAccess<float>> tr(vol->view(), {0.5, -0.25}, vol->access());
    int compared = 0, crossings = 0;
    for (int k = 0; k < 150; ++k) {
        const Vec3 target(7.5 + 6 * u(rng), 6.5 + 5 * u(rng), 8 + 6 * u(rng));
        const Vec3 eye = target + normalize(Vec3(u(rng), u(rng), u(rng))) * 40.0;
        const Ray r{eye, normalize(target - eye)};
        auto got = tr.all(r);
        // The reference: the float-rounded field is the one interpolated; use the volume's own
        // values through a long-double trilinear evaluation along the ray in the box.
        double t0 = 0, t1 = kInf;
        const double hi[3] = {15, 13, 16};
        for (int a = 0; a < 3; ++a) {
            double ta = (0 - r.origin[a]) / r.dir[a], tb = (hi[a] - r.origin[a]) / r.dir[a];
            if (ta > tb) std::swap(ta, tb);
            t0 = std::max(t0, ta);
            t1 = std::min(t1, tb);
        }
        if (t0 >= t1) {
            ASSERT_TRUE(got.empty());
            continue;
        }
        auto field = [&](LD t) {
            LD p[3];
            for (int a = 0; a < 3; ++a)
                p[a] = std::clamp<LD>(LD(r.origin[a]) + LD(r.dir[a]) * t, 0, LD(hi[a]));
            LD c[8];
            uint64_t cell[3];
            for (int a = 0; a < 3; ++a) {
                cell[a] = std::min<uint64_t>(uint64_t(std::floor(p[a])), uint64_t(hi[a]) - 1);
                p[a] -= LD(cell[a]);
            }
            for (int i = 0; i < 8; ++i)
                c[i] = vol->data[vol->layout.index(cell[0] + (i >> 2 & 1), cell[1] + (i >> 1 & 1),
                                                   cell[2] + (i & 1))];
            return testing::trilinearLD(c, p[0], p[1], p[2]);
        };
        // Both surfaces: merge the crossings of each.
        std::vector<std::pair<LD, int>> ref;
        for (int s = 0; s < 2; ++s) {
            const LD iso = s == 0 ? 0.5L : -0.25L;
            const bool inside = field(t0) >= iso;
            auto g = [&](LD t) { return field(LD(t0) + t); };
            for (LD x : testing::oracleAll(g, iso, LD(t1 - t0), inside, 40000))
                ref.push_back({LD(t0) + x, s});
        }
        std::sort(ref.begin(), ref.end());
        // Skip rays where two reference crossings are too close to resolve by sampling.
        bool close = false;
        for (size_t i = 1; i < ref.size(); ++i) close |= ref[i].first - ref[i - 1].first < 5e-3L;
        for (size_t i = 1; i < got.size(); ++i) close |= got[i].t - got[i - 1].t < 5e-3;
        if (close) continue;
        ++compared;
        ASSERT_EQ(got.size(), ref.size()) << "ray " << k;
        for (size_t i = 0; i < ref.size(); ++i) {
            EXPECT_NEAR(got[i].t, double(ref[i].first), 1e-9) << "ray " << k << " crossing " << i;
            EXPECT_EQ(got[i].surface, ref[i].second);
            ++crossings;
        }
    }
    EXPECT_GT(compared, 120);
    EXPECT_GT(crossings, 150);
}

TEST(Traversal, SphereDistanceFieldHitsWithinTheInterpolationError) {
    const double R = 11.0;
    auto vol = MemVolume::make({33, 33, 33}, [](uint64_t x, uint64_t y, uint64_t z) {
        const double dx = double(x) - 16, dy = double(y) - 16, dz = double(z) - 16;
        return float(std::sqrt(dx * dx + dy * dy + dz * dz));
    });
    Tracer<PointerAccess<float>> tr(vol->view(), {R}, vol->access());
    std::mt19937_64 rng(13);
    std::uniform_real_distribution<double> u(-1, 1);
    const Vec3 c(16.0);
    for (int k = 0; k < 1000; ++k) {
        const Vec3 eye = c + normalize(Vec3(u(rng), u(rng), u(rng))) * 60.0;
        const Vec3 aim = c + Vec3(u(rng), u(rng), u(rng)) * 8.0;
        const Ray r{eye, normalize(aim - eye)};
        // Analytic sphere.
        const Vec3 oc = r.origin - c;
        const double bq = dot(oc, r.dir), cq = dot(oc, oc) - R * R, disc = bq * bq - cq;
        auto got = tr.first(r);
        if (disc < 4) continue;  // near-grazing: the interpolated sphere is slightly different
        ASSERT_TRUE(got.has_value()) << k;
        // The interpolated distance field is within ~0.02 of the true distance near r = 11.
        const Vec3 hp = r.at(got->t) - c;
        EXPECT_NEAR(std::sqrt(dot(hp, hp)), R, 0.03);
        EXPECT_NEAR(got->t, -bq - std::sqrt(disc), 0.2);
        // Outward normal of {f ≥ R} points to f < R, i.e. towards the centre... K is outside
        // the sphere here (f = distance), so -∇f points inwards.
        const Vec3 radial = normalize(r.at(got->t) - c);
        EXPECT_GT(dot(got->normal, -radial), 0.99);
        EXPECT_TRUE(got->entering == false);  // the ray starts where f ≥ R (inside K)
    }
}

// -∇f/|∇f| of the trilinear interpolant of vol at global voxel point p, in world units, in long
// double from the textbook weights; on (or within `tie` of) a cell face it returns the normal of
// the cell on either side, since the gradient is discontinuous there.
std::vector<Vec3> interpolantNormals(const MemVolume& vol, const Vec3& p, double tie) {
    const Dims3 dims = vol.layout.dims();
    std::vector<int64_t> cand[3];
    for (int a = 0; a < 3; ++a) {
        const int64_t hiCell = int64_t(dims[a]) - 2;
        const int64_t i = std::clamp<int64_t>(int64_t(std::floor(p[a])), 0, hiCell);
        cand[a].push_back(i);
        const double fr = p[a] - double(i);
        if (fr < tie && i > 0) cand[a].push_back(i - 1);
        if (fr > 1 - tie && i < hiCell) cand[a].push_back(i + 1);
    }
    std::vector<Vec3> out;
    for (int64_t x : cand[0])
        for (int64_t y : cand[1])
            for (int64_t z : cand[2]) {
                const int64_t cell[3] = {x, y, z};
                LD c[8], q[3], g[3] = {0, 0, 0};
                for (int i = 0; i < 8; ++i)
                    c[i] = vol.data[vol.layout.index(uint64_t(x + (i >> 2 & 1)),
                                                     uint64_t(y + (i >> 1 & 1)), uint64_t(z + (i & 1)))];
                for (int a = 0; a < 3; ++a) q[a] = std::clamp<LD>(LD(p[a]) - LD(cell[a]), 0, 1);
                for (int i = 0; i < 8; ++i) {
                    const int bit[3] = {i >> 2 & 1, i >> 1 & 1, i & 1};
                    for (int a = 0; a < 3; ++a) {
                        LD w = bit[a] ? 1 : -1;  // ∂/∂q[a] of the corner's weight
                        for (int b = 0; b < 3; ++b)
                            if (b != a) w *= bit[b] ? q[b] : 1 - q[b];
                        g[a] += c[i] * w;
                    }
                }
                Vec3 gw;
                for (int a = 0; a < 3; ++a) gw[a] = double(g[a] / LD(vol.spacing[size_t(a)]));
                out.push_back(-normalize(gw));
            }
    return out;
}

double angleBetween(const Vec3& a, const Vec3& b) {
    const Vec3 cr(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
    return std::atan2(std::sqrt(dot(cr, cr)), dot(a, b));
}

TEST(Traversal, SampledNormalIsTheInterpolantGradientAtTheRefinedHitPoint) {
    // The sampled method refines a crossing linearly between two samples that may lie in
    // different cells; the reported point must be ray.at(t) and the normal the analytic gradient
    // there (in the cell that holds it), for every dt, lazy or batched, with anisotropic spacing.
    const double R = 11.0;
    auto vol = MemVolume::make({33, 33, 33}, [](uint64_t x, uint64_t y, uint64_t z) {
        const double dx = double(x) - 16, dy = double(y) - 16, dz = double(z) - 16;
        return float(std::sqrt(dx * dx + dy * dy + dz * dz));
    }, MacrocellParams{4, 2});
    std::uniform_real_distribution<double> u(-1, 1);
    for (const std::array<double, 3>& sp : {std::array<double, 3>{1, 1, 1},
                                            std::array<double, 3>{1, 1.5, 0.75}}) {
        vol->spacing = sp;
        const Vec3 c(16 * sp[0], 16 * sp[1], 16 * sp[2]);
        for (double dt : {1.0, 0.5, 0.25, 3.0, 9.0}) {
            Tracer<PointerAccess<float>> lazy(vol->view(), {R}, vol->access(), Method::sampled(dt));
            Tracer<testing::BatchedAccess<PointerAccess<float>>> batched(
                vol->view(), {R}, testing::BatchedAccess(vol->access()), Method::sampled(dt));
            std::mt19937_64 rng(31);
            int hits = 0;
            double worst = 0, worstPos = 0;
            for (int k = 0; k < 600; ++k) {
                const Vec3 eye = c + normalize(Vec3(u(rng), u(rng), u(rng))) * 60.0;
                const Vec3 aim = c + Vec3(u(rng), u(rng), u(rng)) * 9.0;
                const Ray r{eye, normalize(aim - eye)};
                auto h = lazy.first(r);
                auto hb = batched.first(r);
                ASSERT_EQ(h.has_value(), hb.has_value());
                if (!h) continue;
                ASSERT_EQ(h->t, hb->t);
                ASSERT_EQ(h->normal, hb->normal);
                ++hits;
                const Vec3 w = r.at(h->t);
                const Vec3 p(w.x / sp[0], w.y / sp[1], w.z / sp[2]);
                const Vec3 off = h->voxel - p;
                worstPos = std::max(worstPos, std::sqrt(dot(off, off)));
                double best = kInf;
                for (const Vec3& n : interpolantNormals(*vol, p, 1e-9))
                    best = std::min(best, angleBetween(h->normal, n));
                worst = std::max(worst, best);
            }
            EXPECT_GT(hits, 300) << "dt " << dt;
            EXPECT_LT(worstPos, 1e-9) << "dt " << dt << " spacing " << sp[1];
            EXPECT_LT(worst, 1e-9) << "dt " << dt << " spacing " << sp[1] << " (radians)";
        }
    }
}

TEST(Traversal, MacrocellsAndFlatWalkAndBatchingGiveBitwiseTheSameCrossings) {
    std::mt19937_64 rng(14);
    std::uniform_real_distribution<float> nz(0, 1);
    std::vector<float> noise(23 * 19 * 29);
    for (float& v : noise) {  // sparse: about 3% of the voxels are non-zero
        const float a = nz(rng);
        v = a < 0.03f ? a * 3333 : 0;
    }
    auto f = [&](uint64_t x, uint64_t y, uint64_t z) { return noise[(x * 19 + y) * 29 + z]; };
    std::uniform_real_distribution<double> u(-1, 1);
    for (MacrocellParams mp : {MacrocellParams{8, 4}, MacrocellParams{2, 2}, MacrocellParams{3, 3},
                               MacrocellParams{1, 2}}) {
        auto vol = MemVolume::make({23, 19, 29}, f, mp);
        for (Method m : {Method::exact(), Method::exactFloat(), Method::neubauer(2),
                         Method::sampled(0.3)}) {
            Tracer<PointerAccess<float>> flat(vol->view(), {70.0, 40.0}, vol->access(), m, false);
            Tracer<PointerAccess<float>> hier(vol->view(), {70.0, 40.0}, vol->access(), m, true);
            Tracer<testing::BatchedAccess<PointerAccess<float>>> batched(
                vol->view(), {70.0, 40.0}, testing::BatchedAccess(vol->access()), m, true);
            std::mt19937_64 rr(15);
            for (int k = 0; k < 500; ++k) {
                const Vec3 target(11 + 10 * u(rr), 9 + 8 * u(rr), 14 + 12 * u(rr));
                const Vec3 eye = target + normalize(Vec3(u(rr), u(rr), u(rr))) * 50.0;
                const Ray r{eye, normalize(target - eye)};
                auto a = flat.all(r), b = hier.all(r), c = batched.all(r);
                if (m.kind == MethodKind::kSampled) {
                    // Sampling restarts at the entry of each active macrocell after a skip (the
                    // entry is evaluated), so it sees slightly more than the flat caster; the
                    // batched walk must still equal the lazy one.
                    ASSERT_EQ(b.size(), c.size());
                    for (size_t i = 0; i < b.size(); ++i) ASSERT_EQ(b[i].t, c[i].t);
                    continue;
                }
                ASSERT_EQ(a.size(), b.size()) << m.name() << " c=" << mp.cellsPerMacrocell;
                ASSERT_EQ(a.size(), c.size()) << m.name();
                for (size_t i = 0; i < a.size(); ++i) {
                    ASSERT_EQ(a[i].t, b[i].t) << m.name() << " c=" << mp.cellsPerMacrocell
                                              << " g=" << mp.group << " ray " << k << " #" << i
                                              << " of " << a.size();
                    ASSERT_EQ(a[i].t, c[i].t) << m.name();
                    ASSERT_EQ(a[i].surface, b[i].surface);
                    ASSERT_EQ(a[i].normal, b[i].normal);
                }
            }
            EXPECT_LT(hier.counters.voxelReads, flat.counters.voxelReads) << m.name();
            EXPECT_GT(hier.counters.macrocellsSkipped, 0u);
            // Access Many: loadCells per bottom macrocell segment, never a single loadCell
            // (the start side comes from the first macrocell or cell reached; a skipped
            // macrocell on the wrong side, which would need one, only happens with sampling).
            if (m.kind != MethodKind::kSampled) {
                EXPECT_EQ(batched.access.single, 0u) << m.name();
            }
            EXPECT_GT(batched.access.batches, 0u);
            EXPECT_GE(batched.access.cellsLoaded, batched.counters.cellsVisited);
        }
    }
}

// MIP's skips (a macrocell or cell whose max is ≤ the running max, and the end of a macrocell's
// walk once its max is reached) must never drop the true maximum: the value, where it is first
// reached and the voxel are bitwise those of the exhaustive walk that evaluates every cell.
// Volumes with many exact ties (small integers, plateaus, whole blocks at the maximum) and rays
// along the lattice (through voxels, where a cell's corner maximum is reached exactly) are the
// cases where an off-by-one in a skip (> for ≥) would pick a later occurrence or a lower value.
TEST(Traversal, MipSkipsNeverDropTheTrueMaximum) {
    const Dims3 dims{21, 17, 26};
    std::mt19937_64 rng(31);
    std::vector<float> v(dims[0] * dims[1] * dims[2]);
    for (int kind = 0; kind < 3; ++kind) {
        for (size_t i = 0; i < v.size(); ++i) {
            const uint64_t x = i / (dims[1] * dims[2]), y = i / dims[2] % dims[1], z = i % dims[2];
            const uint64_t r = rng();
            if (kind == 0) v[i] = float(r % 5);                       // ties everywhere
            if (kind == 1) v[i] = r % 50 == 0 ? float(r % 7) * 10 : 1;  // sparse spikes
            if (kind == 2)  // plateaus: blocks at the maximum and steps below it
                v[i] = (x / 5 + y / 4 + z / 6) % 3 == 0 ? 9.0f : float((x + y) % 4);
        }
        auto f = [&](uint64_t x, uint64_t y, uint64_t z) {
            return v[(x * dims[1] + y) * dims[2] + z];
        };
        for (MacrocellParams mp : {MacrocellParams{8, 4}, MacrocellParams{2, 2},
                                   MacrocellParams{3, 3}, MacrocellParams{1, 2}}) {
            auto vol = MemVolume::make(dims, f, mp);
            auto tracer = [&](bool macro, bool skips) {
                auto t = std::make_unique<Tracer<PointerAccess<float>>>(
                    vol->view(), std::vector<double>{}, vol->access(), Method::exact(), macro);
                t->setup.mipSkips = skips;
                return t;
            };
            auto ref = tracer(false, false), flat = tracer(false, true), hier = tracer(true, true);
            auto hierAll = tracer(true, false);
            Tracer<testing::BatchedAccess<PointerAccess<float>>> batched(
                vol->view(), {}, testing::BatchedAccess(vol->access()), Method::exact(), true);
            std::mt19937_64 rr(32);
            std::uniform_real_distribution<double> u(-1, 1);
            for (int k = 0; k < 600; ++k) {
                Ray r;
                if (k % 3 == 0) {  // along an axis, through the voxel lattice
                    const int a = k / 3 % 3;
                    Vec3 o(double(rr() % dims[0]), double(rr() % dims[1]), double(rr() % dims[2]));
                    Vec3 d(0.0);
                    d[a] = k % 2 ? 1.0 : -1.0;
                    o[a] = k % 2 ? -3.0 : double(dims[a]) + 2;
                    r = Ray{o, d};
                } else if (k % 3 == 1) {  // a lattice diagonal through voxels
                    const Vec3 o(double(rr() % dims[0]), double(rr() % dims[1]), -1.0);
                    r = Ray{o - Vec3(1.0, 1.0, 0.0) * 1.0, normalize(Vec3(1.0, 1.0, 1.0))};
                } else {
                    const Vec3 target(10 + 10 * u(rr), 8 + 8 * u(rr), 12 + 12 * u(rr));
                    const Vec3 eye = target + normalize(Vec3(u(rr), u(rr), u(rr))) * 40.0;
                    r = Ray{eye, normalize(target - eye)};
                }
                const auto want = ref->trav.maximum(r);
                for (auto* t : {flat.get(), hier.get(), hierAll.get()}) {
                    const auto got = t->trav.maximum(r);
                    ASSERT_EQ(want.has_value(), got.has_value()) << kind << " ray " << k;
                    if (!want) continue;
                    ASSERT_EQ(want->value, got->value) << "kind " << kind << " c="
                                                       << mp.cellsPerMacrocell << " ray " << k;
                    ASSERT_EQ(want->t, got->t) << "kind " << kind << " ray " << k;
                    ASSERT_EQ(want->voxel, got->voxel) << "kind " << kind << " ray " << k;
                }
                const auto got = batched.trav.maximum(r);
                ASSERT_EQ(want.has_value(), got.has_value());
                if (want) {
                    ASSERT_EQ(want->value, got->value) << "batched, kind " << kind << " ray " << k;
                    ASSERT_EQ(want->t, got->t);
                }
            }
            // The skips did skip (else this test would prove nothing about them).
            EXPECT_LT(hier->counters.cellsVisited, hierAll->counters.cellsVisited) << kind;
            EXPECT_LT(hier->counters.macrocellsVisited, hierAll->counters.macrocellsVisited)
                << kind;
        }
    }
}

// Once a ray's running max reaches the max of the macrocell it walks, the rest of that
// macrocell is not even read: in a constant volume every ray examines one cell.
TEST(Traversal, MipStopsAMacrocellOnceItsMaximumIsReached) {
    auto vol = MemVolume::make({33, 33, 33}, [](uint64_t, uint64_t, uint64_t) { return 7.0f; });
    Tracer<PointerAccess<float>> tr(vol->view(), {}, vol->access(), Method::exact(), true);
    const auto m = tr.trav.maximum(Ray{{16.5, 16.25, -5}, {0, 0, 1}});
    ASSERT_TRUE(m.has_value());
    EXPECT_EQ(m->value, 7.0);
    EXPECT_EQ(m->t, 5.0);  // first occurrence: where the ray enters
    EXPECT_EQ(tr.counters.cellsVisited, 1u);
    EXPECT_EQ(tr.counters.voxelReads, 8u);
}

TEST(Traversal, AccessManyListsEachBottomMacrocellSegmentOnce) {
    auto vol = MemVolume::make({33, 33, 33}, [](uint64_t x, uint64_t, uint64_t) { return float(x); });
    Tracer<testing::BatchedAccess<PointerAccess<float>>> tr(vol->view(), {100.0},  // never hit
                                                            testing::BatchedAccess(vol->access()));
    // iso 100 is outside the data: everything is skipped at the top, nothing is loaded.
    auto none = tr.all(Ray{{16, 16, -5}, {0, 0, 1}});
    EXPECT_TRUE(none.empty());
    EXPECT_EQ(tr.access.batches, 0u);
    // iso 20.5: only macrocells spanning x = 20.5 are active; a ray along z at x = 20.7 crosses
    // 4 bottom macrocells (8 cells each) without hitting: 4 loadCells calls of 8 cells.
    Tracer<testing::BatchedAccess<PointerAccess<float>>> t2(vol->view(), {20.9},
                                                            testing::BatchedAccess(vol->access()));
    auto miss = t2.all(Ray{{20.5, 16.5, -5}, {0, 0, 1}});
    EXPECT_TRUE(miss.empty());
    EXPECT_EQ(t2.access.batches, 4u);
    EXPECT_EQ(t2.access.cellsLoaded, 32u);
}

TEST(Traversal, TieRuleVertexFaceAndWholeCellsAtTheIsovalue) {
    // Zero everywhere but: a vertex at 1, a face plane at 1, a block of whole cells at 1.
    const Dims3 dims{24, 24, 24};
    auto vertex = MemVolume::make(dims, [](uint64_t x, uint64_t y, uint64_t z) {
        return float(x == 5 && y == 6 && z == 7);
    }, MacrocellParams{4, 2});
    auto face = MemVolume::make(dims, [](uint64_t x, uint64_t, uint64_t) { return float(x == 9); },
                                MacrocellParams{4, 2});
    auto block = MemVolume::make(dims, [](uint64_t x, uint64_t y, uint64_t z) {
        return float(x >= 8 && x <= 12 && y >= 4 && y <= 15 && z >= 10 && z <= 13);
    }, MacrocellParams{4, 2});
    for (Method m : {Method::exact(), Method::exactFloat(), Method::linear(), Method::neubauer(3)}) {
        // Vertex: rays exactly through it along each axis and along exact diagonals hit it.
        // (Directions with exactly representable components, so that the plane crossings of a
        // diagonal coincide in floating point: t counts steps of d.)
        Tracer<PointerAccess<float>> tv(vertex->view(), {1.0}, vertex->access(), m);
        const Vec3 v(5, 6, 7);
        for (Vec3 d : {Vec3(1, 0, 0), Vec3(0, -1, 0), Vec3(0, 0, 1), Vec3(1, 1, 1), Vec3(-1, 1, -1),
                       Vec3(1, -1, 0), Vec3(0, 1, 1), Vec3(0.5, 0.5, 0.5)}) {
            const Ray r{v - d * 30.0, d};
            auto h = tv.all(r);
            ASSERT_EQ(h.size(), 2u) << m.name() << " d=" << d.x << "," << d.y << "," << d.z;
            const double tol = m.kind == MethodKind::kExactFloat ? 1e-6 : 1e-12;
            EXPECT_NEAR(h[0].t, 30.0, tol);  // in at the vertex ...
            EXPECT_NEAR(h[1].t, 30.0, tol);  // ... and out right after
            EXPECT_TRUE(h[0].entering);
            EXPECT_TRUE(h[0].degenerateNormal || std::isfinite(h[0].normal.x));
        }
        // A ray passing just beside the vertex misses it (float resolves ~1e-7 in a cell).
        const double off = m.kind == MethodKind::kExactFloat ? 1e-5 : 1e-9;
        EXPECT_TRUE(tv.all(Ray{{5 + off, 6, -3}, {0, 0, 1}}).empty()) << m.name();

        // Face x = 9: every ray crossing it hits exactly once (in and out at the plane).
        Tracer<PointerAccess<float>> tf(face->view(), {1.0}, face->access(), m);
        std::mt19937_64 rng(16);
        std::uniform_real_distribution<double> u(0, 1);
        for (int k = 0; k < 300; ++k) {
            const Vec3 p(9, 1 + 21 * u(rng), 1 + 21 * u(rng));
            Vec3 d = normalize(Vec3(0.2 + u(rng), u(rng) - 0.5, u(rng) - 0.5));
            const Ray r{p - d * 15.0, d};
            auto h = tf.all(r);
            ASSERT_GE(h.size(), 1u) << m.name() << " ray " << k;
            EXPECT_NEAR(h[0].t, 15.0, m.kind == MethodKind::kExactFloat ? 1e-5 : 1e-9) << m.name();
            EXPECT_TRUE(h[0].entering);
            EXPECT_NEAR(h[0].normal.x, -1.0, 1e-9);
        }
        // Block: hit iff the ray meets the closed box [8,12]×[4,15]×[10,13], at its entry.
        Tracer<PointerAccess<float>> tb(block->view(), {1.0}, block->access(), m);
        const Vec3 lo(8, 4, 10), hi(12, 15, 13);
        int hits = 0;
        for (int k = 0; k < 2000; ++k) {
            const Vec3 eye(30 * u(rng) - 3, 30 * u(rng) - 3, -20);
            const Vec3 aim(2 + 18 * u(rng), 2 + 18 * u(rng), 12);
            const Ray r{eye, normalize(aim - eye)};
            double t0 = 0, t1 = kInf;
            for (int a = 0; a < 3; ++a) {
                double ta = (lo[a] - r.origin[a]) / r.dir[a], tb2 = (hi[a] - r.origin[a]) / r.dir[a];
                if (ta > tb2) std::swap(ta, tb2);
                t0 = std::max(t0, ta);
                t1 = std::min(t1, tb2);
            }
            auto h = tb.first(r);
            if (std::abs(t1 - t0) < 1e-9) continue;  // grazing the block's edge: ambiguous
            ASSERT_EQ(h.has_value(), t0 < t1) << m.name() << " ray " << k;
            if (h) {
                ++hits;
                EXPECT_NEAR(h->t, t0, m.kind == MethodKind::kExactFloat ? 1e-5 : 1e-9) << m.name();
            }
        }
        EXPECT_GT(hits, 100);
    }
    // A ray along the block's face (in the plane z = 10, inside the block's x range) touches the
    // closed set: it hits where it enters the face.
    Tracer<PointerAccess<float>> tb(block->view(), {1.0}, block->access());
    auto graze = tb.first(Ray{{10, -5, 10}, {0, 1, 0}});
    ASSERT_TRUE(graze.has_value());
    EXPECT_NEAR(graze->t, 9.0, 1e-12);
}

TEST(Traversal, RaysAlongAxesDiagonalsEdgesAndFacesOfAPlaneThroughVertices) {
    // f = x + y + z: the plane f = 30 passes exactly through voxels (vertices), edges and faces.
    const Plane pl{{1, 1, 1}, 0};
    auto vol = MemVolume::make({21, 21, 21}, pl, MacrocellParams{4, 2});
    for (Method m : {Method::exact(), Method::exactFloat(), Method::linear(), Method::sampled(0.25)}) {
        Tracer<PointerAccess<float>> tr(vol->view(), {30.0}, vol->access(), m);
        struct Case {
            Vec3 o, d;
        };
        std::vector<Case> cases;
        // Axis-aligned rays through vertices (integer y, z), edges (one integer) and open faces.
        for (double y : {10.0, 10.5, 3.25})
            for (double z : {10.0, 10.5, 7.0}) cases.push_back({{-5, y, z}, {1, 0, 0}});
        for (double x : {0.0, 10.0, 20.0}) cases.push_back({{x, 10, -5}, {0, 0, 1}});
        // Exactly diagonal rays through vertices (10,10,10) and through edge midpoints.
        cases.push_back({{0, 0, 0}, normalize(Vec3(1, 1, 1))});
        cases.push_back({{0.5, 0, 0}, normalize(Vec3(1, 1, 1))});
        cases.push_back({{0, 0, 20}, normalize(Vec3(1, 1, -1))});
        cases.push_back({{0, 20, 10}, normalize(Vec3(1, -1, 0))});  // lies in f = 30: no change
        cases.push_back({{20, 0, 0}, normalize(Vec3(-1, 1, 1))});
        cases.push_back({{0, 10, 10}, normalize(Vec3(1, 1, 0))});
        // Rays lying in a cell face plane (z = 12 exactly) and along an edge line (y, z integer).
        cases.push_back({{-2, 3, 12}, normalize(Vec3(1, 0.5, 0))});
        cases.push_back({{-2, 9, 12}, {1, 0, 0}});
        const Vec3 lo(0.0), hi(20.0);
        for (const Case& c : cases) {
            const Ray r{c.o, c.d};
            auto ref = planeHit(pl, 30.0, r, lo, hi);
            auto got = tr.all(r);
            ASSERT_EQ(got.size(), ref ? 1u : 0u)
                << m.name() << " o=" << c.o.x << "," << c.o.y << "," << c.o.z;
            if (ref) {
                EXPECT_NEAR(got[0].t, *ref, m.kind == MethodKind::kExactFloat ? 2e-5 : 1e-12)
                    << m.name();
            }
        }
    }
}

TEST(Traversal, WatertightUnderSubPixelJitter) {
    // Orthographic rays (a jittered lattice) through planes whose isovalue sits exactly on voxel
    // values: every ray crossing the plane inside the box reports exactly one crossing.
    for (const Plane& pl : {Plane{{1, 2, 3}, 0}, Plane{{1, 1, 1}, 0}, Plane{{0, 0, 1}, 0}}) {
        auto vol = MemVolume::make({17, 17, 17}, pl, MacrocellParams{4, 2});
        const double iso = pl.n.z == 1 && pl.n.x == 0 ? 8.0 : 24.0;
        for (Method m : {Method::exact(), Method::exactFloat(), Method::linear(), Method::neubauer(2),
                         Method::sampled(0.5)}) {
            Tracer<PointerAccess<float>> tr(vol->view(), {iso}, vol->access(), m);
            std::mt19937_64 rng(17);
            std::uniform_real_distribution<double> u(0, 1);
            for (const Vec3& dir : {Vec3(0, 0, 1), normalize(Vec3(1, 1, 1)), normalize(Vec3(0.3, -0.2, 1)),
                                    Vec3(1, 0, 0)}) {
                const Vec3 side = std::abs(dir.x) < 0.9 ? Vec3(1, 0, 0) : Vec3(0, 1, 0);
                Vec3 a = side - dir * dot(side, dir);
                a = normalize(a);
                const Vec3 b(dir.y * a.z - dir.z * a.y, dir.z * a.x - dir.x * a.z,
                             dir.x * a.y - dir.y * a.x);
                int holes = 0, doubles = 0, rays = 0;
                for (int frame = 0; frame < 6; ++frame) {
                    // Frame 0: the unjittered lattice lands on vertices and edges exactly.
                    const double jx = frame == 0 ? 0 : u(rng), jy = frame == 0 ? 0 : u(rng);
                    for (int i = -24; i <= 24; ++i)
                        for (int j = -24; j <= 24; ++j) {
                            const Vec3 o = Vec3(8.0) + a * (0.5 * (i + jx)) + b * (0.5 * (j + jy)) -
                                           dir * 40.0;
                            const Ray r{o, dir};
                            auto ref = planeHit(pl, iso, r, Vec3(0.0), Vec3(16.0));
                            auto got = tr.all(r);
                            ++rays;
                            if (ref && got.empty()) ++holes;
                            if (got.size() > 1) ++doubles;
                            if (!ref && !got.empty()) {
                                // Only allowed where the crossing sits on the box boundary.
                                EXPECT_TRUE(false) << m.name() << " spurious hit";
                            }
                            if (ref && got.size() == 1) {
                                // Sampling with macrocells: a crossing between a chain's last
                                // sample and the exit into a skipped macrocell on the other side
                                // is reported at that macrocell's entry (docs/renderer.md), at
                                // most dt late; everything else is exact for a plane.
                                const double tol = m.kind == MethodKind::kSampled ? m.dt : 3e-4;
                                EXPECT_NEAR(got[0].t, *ref, tol) << m.name();
                            }
                        }
                }
                EXPECT_EQ(holes, 0) << m.name() << " rays " << rays;
                EXPECT_EQ(doubles, 0) << m.name();
            }
        }
    }
}

TEST(Traversal, ZeroGradientAtTheHit) {
    // f = (x - 1)(y - 1) on a 3×3×3 volume: zero set x = 1 or y = 1, gradient 0 on the line
    // x = y = 1. Along the anti-diagonal x = s, y = 2 - s the function is -(s - 1)² ≤ 0: it
    // touches 0 only on that line, where it hits by the tie rule, with no gradient.
    auto vol = MemVolume::make({3, 3, 3}, [](uint64_t x, uint64_t y, uint64_t) {
        return float((double(x) - 1) * (double(y) - 1));
    });
    const Vec3 d(1, -1, 0);  // exact, so the x and y planes are crossed at the same t
    const Ray r{Vec3(1, 1, 0.5) - d * 2.0, d};
    for (Method m : {Method::exact(), Method::exactFloat(), Method::linear(), Method::neubauer(2)}) {
        Tracer<PointerAccess<float>> tr(vol->view(), {0.0}, vol->access(), m);
        auto h = tr.first(r);
        ASSERT_TRUE(h.has_value()) << m.name();
        // At a double root the exact methods stop within √ε of it, where the gradient is tiny
        // but not zero; the endpoint methods land on it exactly.
        EXPECT_NEAR(h->t, 2.0, 1e-3) << m.name();
        EXPECT_NEAR(dot(h->normal, h->normal), 1.0, 1e-12) << m.name();
        if (m.kind == MethodKind::kLinear || m.kind == MethodKind::kNeubauer) {
            EXPECT_EQ(h->t, 2.0);
            EXPECT_TRUE(h->degenerateNormal);
            EXPECT_EQ(h->normal, -normalize(d));  // faces the ray
            EXPECT_EQ(tr.counters.degenerateNormals, 1u);
        }
    }
    // Entering a whole cell at the isovalue: the gradient there is exactly zero too.
    auto blockVol = MemVolume::make({4, 4, 4}, [](uint64_t x, uint64_t, uint64_t) {
        return float(x >= 2 ? 1 : 0);
    });
    Tracer<PointerAccess<float>> tb(blockVol->view(), {1.0}, blockVol->access());
    auto hb = tb.first(Ray{{-1, 1.5, 1.5}, {1, 0, 0}});
    ASSERT_TRUE(hb.has_value());
    EXPECT_EQ(hb->t, 3.0);
    EXPECT_NEAR(hb->normal.x, -1.0, 1e-12);  // from the cell before, where f rises
}

TEST(Traversal, CameraInsideOnTheBoundaryAndFarAway) {
    const double R = 9.0;
    auto vol = MemVolume::make({33, 33, 33}, [](uint64_t x, uint64_t y, uint64_t z) {
        const double dx = double(x) - 16, dy = double(y) - 16, dz = double(z) - 16;
        return float(std::sqrt(dx * dx + dy * dy + dz * dz));
    });
    Tracer<PointerAccess<float>> tr(vol->view(), {R}, vol->access());
    std::mt19937_64 rng(18);
    std::uniform_real_distribution<double> u(-1, 1);
    const Vec3 c(16.0);
    // Inside, at the centre (f = 0 < R, outside K): every direction hits the sphere from within.
    for (int k = 0; k < 300; ++k) {
        const Ray r{c, normalize(Vec3(u(rng), u(rng), u(rng)))};
        auto h = tr.first(r);
        ASSERT_TRUE(h.has_value());
        EXPECT_NEAR(h->t, R, 0.05);
        EXPECT_TRUE(h->entering);
    }
    // On the boundary face x = 0, looking in; and on it looking out (nothing in front).
    auto in = tr.first(Ray{{0, 16, 16}, {1, 0, 0}});
    ASSERT_TRUE(in.has_value());
    EXPECT_NEAR(in->t, 16 - R, 1e-5);
    EXPECT_FALSE(tr.first(Ray{{0, 16, 16}, {-1, 0, 0}}).has_value());
    EXPECT_FALSE(tr.first(Ray{{32, 16, 16}, normalize(Vec3(1, 0.3, 0))}).has_value());
    // 10⁶ voxels away: the hit distance keeps its absolute accuracy.
    for (int k = 0; k < 100; ++k) {
        const Vec3 dir = normalize(Vec3(u(rng), u(rng), u(rng)));
        const Vec3 eye = c - dir * 1e6;
        const Ray r{eye, normalize(c + Vec3(u(rng), u(rng), u(rng)) * 0.5 - eye)};
        auto far = tr.first(r);
        ASSERT_TRUE(far.has_value());
        const Vec3 oc = r.origin - c;
        const double bq = dot(oc, r.dir), cq = dot(oc, oc) - R * R;
        const double tRef = -bq - std::sqrt(bq * bq - cq);
        EXPECT_NEAR(far->t, tRef, 0.05);
        // Same ray started near the volume: identical hit point within 1e-9 voxels.
        const Ray nearRay{r.at(1e6 - 40), r.dir};
        auto nr = tr.first(nearRay);
        ASSERT_TRUE(nr.has_value());
        EXPECT_NEAR(far->voxel.x, nr->voxel.x, 1e-8);
        EXPECT_NEAR(far->voxel.y, nr->voxel.y, 1e-8);
        EXPECT_NEAR(far->voxel.z, nr->voxel.z, 1e-8);
    }
}

TEST(Traversal, FarCornerOfA1920x2048x2048Volume) {
    // The full volume is never allocated: a procedural policy synthesises voxels in global
    // coordinates (checking the bricked index of each through the layout's tables against
    // equations (1)–(2)), and the macrocell grid covers a 33³ sub-box at the far corner.
    const Dims3 full{1920, 2048, 2048};
    auto layout = volume::BrickLayout::create(full, volume::VoxelType::kUint8);
    ASSERT_TRUE(layout.ok());
    const Dims3 sub{33, 33, 33};
    const Dims3 origin{full[0] - sub[0], full[1] - sub[1], full[2] - sub[2]};
    // f = (x + y + z) / 3 - 2000: a plane through the sub-box, exact in float.
    const Plane pl{{1.0 / 4, 1.0 / 4, 1.0 / 2}, -1500.0};
    auto field = [&](uint64_t x, uint64_t y, uint64_t z) { return pl(x, y, z); };
    auto grid = volume::MacrocellGrid::buildFrom(sub, {}, [&](uint64_t x, uint64_t y, uint64_t z) {
        return field(origin[0] + x, origin[1] + y, origin[2] + z);
    });
    VolumeView vv;
    vv.grid = &grid;
    vv.origin = origin;
    uint64_t bad = 0;
    const double iso = pl(origin[0] + 16, origin[1] + 16, origin[2] + 16) + 0.3;
    for (Method m : {Method::exact(), Method::exactFloat(), Method::linear()}) {
        Tracer<ProceduralAccess> tr(vv, {iso}, ProceduralAccess(field, &*layout, &bad), m);
        std::mt19937_64 rng(19);
        std::uniform_real_distribution<double> u(-1, 1);
        const Vec3 lo{double(origin[0]), double(origin[1]), double(origin[2])};
        const Vec3 hi{double(full[0] - 1), double(full[1] - 1), double(full[2] - 1)};
        const Vec3 c = (lo + hi) * 0.5;
        int hits = 0;
        for (int k = 0; k < 500; ++k) {
            const Vec3 eye = c + normalize(Vec3(u(rng), u(rng), u(rng))) * 100.0;
            const Ray r{eye, normalize(c + Vec3(u(rng), u(rng), u(rng)) * 14.0 - eye)};
            auto ref = planeHit(pl, iso, r, lo, hi);
            auto got = tr.first(r);
            ASSERT_EQ(ref.has_value(), got.has_value()) << m.name() << " " << k;
            if (!ref) continue;
            ++hits;
            // Float works in cell-local coordinates on corners minus the isovalue, so it keeps
            // ~1e-6 voxels even 2000 voxels from the origin.
            EXPECT_NEAR(got->t, *ref, m.kind == MethodKind::kExactFloat ? 5e-6 : 1e-9) << m.name();
            EXPECT_GE(got->voxel.x, lo.x);
            EXPECT_LE(got->voxel.z, hi.z);
        }
        EXPECT_GT(hits, 200);
        // The far corner itself: a ray along the last edge of the volume.
        auto edge = tr.all(Ray{{hi.x, hi.y, lo.z - 10}, {0, 0, 1}});
        auto refEdge = planeHit(pl, iso, Ray{{hi.x, hi.y, lo.z - 10}, {0, 0, 1}}, lo, hi);
        ASSERT_EQ(edge.empty(), !refEdge.has_value());
        if (refEdge) {
            EXPECT_NEAR(edge[0].t, *refEdge, m.kind == MethodKind::kExactFloat ? 5e-6 : 1e-9);
        }
    }
    EXPECT_EQ(bad, 0u);
}

TEST(Traversal, TinyVolumes) {
    // 1×1×1: no cell, nothing to hit, no crash.
    auto one = MemVolume::make({1, 1, 1}, [](uint64_t, uint64_t, uint64_t) { return 5.0f; });
    Tracer<PointerAccess<float>> t1(one->view(), {5.0}, one->access());
    EXPECT_FALSE(t1.first(Ray{{0, 0, -1}, {0, 0, 1}}).has_value());
    EXPECT_FALSE(t1.first(Ray{{0, 0, 0}, {0, 0, 1}}).has_value());
    // Flat volumes (one axis of one voxel) have no cells either.
    auto flat = MemVolume::make({5, 1, 5}, [](uint64_t x, uint64_t, uint64_t) { return float(x); });
    Tracer<PointerAccess<float>> tf(flat->view(), {2.0}, flat->access());
    EXPECT_FALSE(tf.first(Ray{{-1, 0, 2}, {1, 0, 0}}).has_value());
    // 2×2×2: one cell with f = x·y·z; the diagonal from outside hits where s³ = 1/8.
    auto two = MemVolume::make({2, 2, 2}, [](uint64_t x, uint64_t y, uint64_t z) {
        return float(x * y * z);
    });
    Tracer<PointerAccess<float>> t2(two->view(), {0.125}, two->access());
    const Vec3 d = normalize(Vec3(1, 1, 1));
    auto h = t2.first(Ray{Vec3(-1.0), d});
    ASSERT_TRUE(h.has_value());
    EXPECT_NEAR(h->t, std::sqrt(3.0) * 1.5, 1e-12);
    // The whole cell at the isovalue: the ray starts inside (f = iso) and never leaves.
    auto flatIso = MemVolume::make({2, 2, 2}, [](uint64_t, uint64_t, uint64_t) { return 3.0f; });
    Tracer<PointerAccess<float>> t3(flatIso->view(), {3.0}, flatIso->access());
    EXPECT_FALSE(t3.first(Ray{Vec3(-1.0), d}).has_value());
}

TEST(Traversal, StepsAreBoundedOnHostileInput) {
    auto vol = MemVolume::make({9, 9, 9}, [](uint64_t x, uint64_t, uint64_t) { return float(x); });
    Tracer<PointerAccess<float>> tr(vol->view(), {4.5}, vol->access());
    const double nan = std::nan("");
    EXPECT_FALSE(tr.first(Ray{{nan, 0, 0}, {1, 0, 0}}).has_value());
    EXPECT_FALSE(tr.first(Ray{{-1, 4, 4}, {nan, 0, 0}}).has_value());
    EXPECT_FALSE(tr.first(Ray{{-1, 4, 4}, {0, 0, 0}}).has_value());
    EXPECT_FALSE(tr.first(Ray{{-1, 4, 4}, {kInf, 0, 0}}).has_value());
    // A direction with tiny components still terminates and hits.
    auto h = tr.first(Ray{{-1, 4, 4}, normalize(Vec3(1, 1e-300, -1e-300))});
    ASSERT_TRUE(h.has_value());
    EXPECT_NEAR(h->t, 5.5, 1e-12);
    EXPECT_LT(tr.counters.cellsVisited, 100u);
}

}  // namespace
}  // namespace vmdsm::render
