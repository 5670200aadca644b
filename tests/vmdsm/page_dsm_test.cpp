#include "vmdsm/page_dsm.h"

#include <gtest/gtest.h>

#include <atomic>
#include <thread>
#include <vector>

#include "test_volumes.h"
#include "vmdsm/local_transport.h"
#include "vmdsm/userfaultfd.h"
#include "volume/voxel_access.h"

namespace vmdsm::dsm {
namespace {

using testing::makeLayout;
using testing::makeOracleSource;
using testing::oracleValue;

#define SKIP_WITHOUT_UFFD()                                                   \
    do {                                                                      \
        std::string why = uffd::unavailableReason();                          \
        if (!why.empty()) GTEST_SKIP() << "userfaultfd unavailable: " << why; \
    } while (0)

struct Cluster {
    // `nodes` DSMs in one process over an in-process transport; all ranks own bricks.
    Cluster(const volume::BrickLayout& l, int nodes, PageDsmConfig cfg,
            OwnershipKind kind = OwnershipKind::kRoundRobin)
        : hub(nodes), source(makeOracleSource(l)) {
        auto map = OwnershipMap::create(kind, l.numBricks(), nodes).value();
        for (int r = 0; r < nodes; ++r) {
            auto d = PageDsm::create(l, map, r, source.get(), hub.endpoint(r), cfg);
            EXPECT_TRUE(d.ok()) << (d.ok() ? "" : d.message());
            if (d.ok()) dsm.push_back(std::move(d.value()));
        }
    }
    LocalTransportHub hub;
    std::unique_ptr<FunctionBrickSource> source;
    std::vector<std::unique_ptr<PageDsm>> dsm;
};

void expectAllVoxels(const volume::BrickLayout& l, const PageDsm& d) {
    volume::PointerAccess<uint8_t> a(l, d.data());
    const auto& p = l.paddedDims();
    uint64_t bad = 0;
    for (uint64_t x = 0; x < p[0]; ++x)
        for (uint64_t y = 0; y < p[1]; ++y)
            for (uint64_t z = 0; z < p[2]; ++z)
                if (a.voxel(x, y, z) != float(oracleValue(x, y, z))) ++bad;
    EXPECT_EQ(bad, 0u);
}

class PageDsmModes : public ::testing::TestWithParam<std::tuple<uint64_t, PageDsmConfig::Resolve>> {};

TEST_P(PageDsmModes, EveryVoxelEqualsTheSource) {
    SKIP_WITHOUT_UFFD();
    auto l = makeLayout({70, 64, 40});
    PageDsmConfig cfg;
    cfg.unitBytes = std::get<0>(GetParam());
    cfg.resolve = std::get<1>(GetParam());
    cfg.cacheBytes = l.totalBytes();
    Cluster c(l, 3, cfg);
    ASSERT_EQ(c.dsm.size(), 3u);
    for (auto& d : c.dsm) expectAllVoxels(l, *d);
    for (auto& d : c.dsm) {
        EXPECT_TRUE(d->status().ok());
        auto s = d->stats();
        EXPECT_GT(s.fetches, 0u);
        EXPECT_EQ(s.evictions, 0u);
        EXPECT_EQ(s.fetchedBytes + s.ownedBytes, l.totalBytes());
    }
}

INSTANTIATE_TEST_SUITE_P(
    UnitsAndResolvePaths, PageDsmModes,
    ::testing::Combine(::testing::Values(uint64_t(4096), uint64_t(32768)),
                       ::testing::Values(PageDsmConfig::Resolve::kCopy,
                                         PageDsmConfig::Resolve::kContinue)));

TEST(PageDsm, BudgetOfAFewBricksEvictsAndStaysCorrect) {
    SKIP_WITHOUT_UFFD();
    auto l = makeLayout({96, 96, 64});  // 3x3x2 = 18 bricks
    for (auto resolve : {PageDsmConfig::Resolve::kCopy, PageDsmConfig::Resolve::kContinue}) {
        PageDsmConfig cfg;
        cfg.unitBytes = 32768;
        cfg.cacheBytes = 3 * 32768;
        cfg.evictBatchBytes = 32768;
        cfg.resolve = resolve;
        Cluster c(l, 2, cfg);
        ASSERT_EQ(c.dsm.size(), 2u);
        for (int pass = 0; pass < 2; ++pass) expectAllVoxels(l, *c.dsm[0]);
        auto s = c.dsm[0]->stats();
        EXPECT_GT(s.evictions, 0u);
        EXPECT_LE(s.cachedBytes, cfg.cacheBytes);
        EXPECT_GT(s.fetches, l.numBricks() / 2);  // refetched after eviction
        EXPECT_TRUE(c.dsm[0]->status().ok());
    }
}

TEST(PageDsm, ManyThreadsFaultingTheSamePagesAtOnce) {
    SKIP_WITHOUT_UFFD();
    auto l = makeLayout({64, 64, 64});
    PageDsmConfig cfg;
    cfg.unitBytes = 32768;
    cfg.handlerThreads = 2;
    Cluster c(l, 2, cfg);
    ASSERT_EQ(c.dsm.size(), 2u);
    for (int round = 0; round < 5; ++round) {
        c.dsm[0]->evictAll();
        std::atomic<uint64_t> bad{0};
        std::atomic<bool> go{false};
        std::vector<std::thread> ts;
        for (int t = 0; t < 8; ++t)
            ts.emplace_back([&, t] {
                volume::PointerAccess<uint8_t> a(l, c.dsm[0]->data());
                while (!go.load()) {
                }
                // Every thread walks every brick, starting at the same one.
                for (uint64_t x = 0; x < 64; x += 3)
                    for (uint64_t y = 0; y < 64; y += 5)
                        for (uint64_t z = (uint64_t(t) * 7) % 64; z < 64; z += 9)
                            if (a.voxel(x, y, z) != float(oracleValue(x, y, z))) ++bad;
            });
        go = true;
        for (auto& t : ts) t.join();
        EXPECT_EQ(bad.load(), 0u);
    }
    auto s = c.dsm[0]->stats();
    // One request per unit in flight: never more fetches than units per round.
    EXPECT_LE(s.fetches, 5 * l.numBricks());
    EXPECT_TRUE(c.dsm[0]->status().ok());
}

TEST(PageDsm, BudgetSmallerThanOneUnitIsRefused) {
    SKIP_WITHOUT_UFFD();
    auto l = makeLayout({32, 32, 32});
    LocalTransportHub hub(1);
    auto src = makeOracleSource(l);
    auto map = OwnershipMap::create(OwnershipKind::kRoundRobin, l.numBricks(), 1).value();
    PageDsmConfig cfg;
    cfg.cacheBytes = 1000;
    auto d = PageDsm::create(l, map, 0, src.get(), hub.endpoint(0), cfg);
    ASSERT_FALSE(d.ok());
    EXPECT_NE(d.message().find("smaller than one unit"), std::string::npos) << d.message();
}

TEST(PageDsm, OwnerGoneWithoutFallbackGivesAClearErrorNotAHang) {
    SKIP_WITHOUT_UFFD();
    auto l = makeLayout({64, 32, 32});  // 2 bricks: rank 0 owns brick 0, rank 1 brick 1
    PageDsmConfig cfg;
    cfg.fallbackToSource = false;
    cfg.fetchTimeout = std::chrono::milliseconds(200);
    std::atomic<int> errors{0};
    cfg.onError = [&](const Error&) { ++errors; };
    Cluster c(l, 2, cfg);
    ASSERT_EQ(c.dsm.size(), 2u);
    c.hub.setHung(1, true);
    volume::PointerAccess<uint8_t> a(l, c.dsm[0]->data());
    const auto t0 = std::chrono::steady_clock::now();
    float v = a.voxel(40, 0, 0);  // brick 1: faults, times out, is zero-filled
    const auto waited = std::chrono::steady_clock::now() - t0;
    EXPECT_EQ(v, 0.0f);
    EXPECT_LT(waited, std::chrono::seconds(3));
    Status s = c.dsm[0]->status();
    ASSERT_FALSE(s.ok());
    EXPECT_NE(s.message().find("owned by rank 1"), std::string::npos) << s.message();
    EXPECT_NE(s.message().find("brick 1"), std::string::npos) << s.message();
    EXPECT_NE(s.message().find("timed out"), std::string::npos) << s.message();
    EXPECT_EQ(errors.load(), 1);
    c.hub.setHung(1, false);
}

// docs/dsm.md "Failures": the zeros that release a faulting thread are a stand-in, never data.
// A reader's mark says so for the reads that saw them, the stand-in is unmapped after the grace
// period, and the next touch faults and fails again instead of reading zeros as if they were
// the volume (before, the poisoned unit stayed mapped and later reads were silently zeros).
class PageDsmStandIn : public ::testing::TestWithParam<PageDsmConfig::Resolve> {};

TEST_P(PageDsmStandIn, AZeroFilledUnitIsNeverReadAsDataAgain) {
    SKIP_WITHOUT_UFFD();
    auto l = makeLayout({64, 32, 32});  // 2 bricks: rank 0 owns brick 0, rank 1 brick 1
    PageDsmConfig cfg;
    cfg.fallbackToSource = false;
    cfg.resolve = GetParam();
    cfg.fetchTimeout = std::chrono::milliseconds(200);
    cfg.poisonGraceMs = 500;  // long enough for the checks below on a busy machine
    Cluster c(l, 2, cfg);
    ASSERT_EQ(c.dsm.size(), 2u);
    PageDsm& d = *c.dsm[0];
    volume::PointerAccess<uint8_t> a(l, d.data());
    // Reads of owned data are clean.
    ReadMark m = d.readMark();
    EXPECT_EQ(a.voxel(3, 4, 5), float(oracleValue(3, 4, 5)));
    EXPECT_TRUE(d.readsClean(m));

    c.hub.setDown(1, true);
    m = d.readMark();
    EXPECT_EQ(a.voxel(40, 0, 0), 0.0f);  // brick 1: the owner is gone, zeros stand in
    EXPECT_FALSE(d.readsClean(m));
    // While the stand-in is mapped every new mark is stale: a read now could see it.
    m = d.readMark();
    EXPECT_TRUE(m.stale);
    EXPECT_FALSE(d.readsClean(m));

    // After the grace period the stand-in is gone: a fresh mark is clean again...
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (d.readMark().stale && std::chrono::steady_clock::now() < until)
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    m = d.readMark();
    ASSERT_FALSE(m.stale) << "the zero-filled unit was never unmapped";
    EXPECT_EQ(a.voxel(3, 4, 5), float(oracleValue(3, 4, 5)));
    EXPECT_TRUE(d.readsClean(m));
    // ...and touching the lost brick again faults and fails again (at once: the owner is known
    // to have failed), so that read is not clean either.
    const uint64_t failuresBefore = d.stats().failures;
    m = d.readMark();
    const auto t0 = std::chrono::steady_clock::now();
    EXPECT_EQ(a.voxel(41, 1, 1), 0.0f);
    EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::milliseconds(150));
    EXPECT_FALSE(d.readsClean(m));
    EXPECT_EQ(d.stats().failures, failuresBefore + 1);
    c.hub.setDown(1, false);
}

INSTANTIATE_TEST_SUITE_P(CopyAndContinue, PageDsmStandIn,
                         ::testing::Values(PageDsmConfig::Resolve::kCopy,
                                           PageDsmConfig::Resolve::kContinue));

TEST(PageDsm, OwnerGoneWithFallbackFillsFromTheSource) {
    SKIP_WITHOUT_UFFD();
    auto l = makeLayout({64, 64, 32});
    PageDsmConfig cfg;
    cfg.fallbackToSource = true;
    Cluster c(l, 2, cfg);
    ASSERT_EQ(c.dsm.size(), 2u);
    c.hub.setDown(1, true);
    expectAllVoxels(l, *c.dsm[0]);
    EXPECT_TRUE(c.dsm[0]->status().ok());
    EXPECT_GT(c.dsm[0]->stats().fallbackFills, 0u);
    c.hub.setDown(1, false);
}

TEST(PageDsm, SlabOwnershipAndWiderVoxels) {
    SKIP_WITHOUT_UFFD();
    auto l = makeLayout({50, 40, 33}, volume::VoxelType::kUint16);
    PageDsmConfig cfg;
    cfg.unitBytes = 32768;  // half a 64 KB brick
    auto src = makeOracleSource(l);
    LocalTransportHub hub(3);
    auto map = OwnershipMap::create(OwnershipKind::kSlab, l.numBricks(), 3).value();
    std::vector<std::unique_ptr<PageDsm>> d;
    for (int r = 0; r < 3; ++r) d.push_back(PageDsm::create(l, map, r, src.get(), hub.endpoint(r), cfg).value());
    volume::PointerAccess<uint16_t> a(l, d[1]->data());
    for (uint64_t x = 0; x < 64; ++x)
        for (uint64_t y = 0; y < 64; y += 3)
            for (uint64_t z = 0; z < 64; z += 2) ASSERT_EQ(a.voxel(x, y, z), float(oracleValue(x, y, z)));
}

}  // namespace
}  // namespace vmdsm::dsm
