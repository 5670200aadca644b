#include "vmdsm/object_dsm.h"

#include <gtest/gtest.h>

#include <atomic>
#include <thread>
#include <vector>

#include "test_volumes.h"
#include "vmdsm/local_transport.h"
#include "vmdsm/object_access.h"

namespace vmdsm::dsm {
namespace {

using testing::makeLayout;
using testing::makeOracleSource;
using testing::oracleValue;

struct ObjCluster {
    ObjCluster(const volume::BrickLayout& l, int nodes, ObjectDsmConfig cfg)
        : hub(nodes), source(makeOracleSource(l)) {
        auto map = OwnershipMap::create(OwnershipKind::kRoundRobin, l.numBricks(), nodes).value();
        for (int r = 0; r < nodes; ++r) {
            auto d = ObjectDsm::create(l, map, r, source.get(), hub.endpoint(r), cfg);
            EXPECT_TRUE(d.ok()) << (d.ok() ? "" : d.message());
            if (d.ok()) dsm.push_back(std::move(d.value()));
        }
    }
    LocalTransportHub hub;
    std::unique_ptr<FunctionBrickSource> source;
    std::vector<std::unique_ptr<ObjectDsm>> dsm;
};

template <typename Access>
uint64_t countBadCells(const volume::BrickLayout& l, Access& a) {
    const auto& p = l.paddedDims();
    uint64_t bad = 0;
    std::vector<volume::CellCoord> cells;
    for (uint64_t x = 0; x + 1 < p[0]; ++x)
        for (uint64_t y = 0; y + 1 < p[1]; ++y) {
            cells.clear();
            for (uint64_t z = 0; z + 1 < p[2]; ++z) cells.push_back({x, y, z});
            std::vector<volume::CellCorners> out(cells.size());
            a.loadCells(cells.data(), cells.size(), out.data());
            for (size_t i = 0; i < cells.size(); ++i)
                for (int k = 0; k < 8; ++k)
                    if (out[i].v[k] != float(oracleValue(x + (k >> 2 & 1), y + (k >> 1 & 1),
                                                         cells[i].z + (k & 1))))
                        ++bad;
        }
    return bad;
}

class ObjectDsmAssoc : public ::testing::TestWithParam<unsigned> {};

TEST_P(ObjectDsmAssoc, EveryCellThroughEveryAccessPatternEqualsTheSource) {
    auto l = makeLayout({70, 40, 64});
    ObjectDsmConfig cfg;
    cfg.assoc = GetParam();
    cfg.cacheBytes = 16 * l.bytesPerBrick();  // smaller than the 18 bricks: replacements happen
    ObjCluster c(l, 3, cfg);
    ASSERT_EQ(c.dsm.size(), 3u);
    {
        ObjectAccess1<uint8_t> a1(*c.dsm[0]);
        EXPECT_EQ(countBadCells(l, a1), 0u);
        ObjectAccess8<uint8_t> a8(*c.dsm[1]);
        EXPECT_EQ(countBadCells(l, a8), 0u);
        ObjectAccessMany<uint8_t> am(*c.dsm[2]);
        EXPECT_EQ(countBadCells(l, am), 0u);
        // The paper's Table 2 ordering: Access 1 > Access 8 > Access Many acquires.
        EXPECT_GT(a1.counters().acquires, a8.counters().acquires);
        EXPECT_GT(a8.counters().acquires, am.counters().acquires);
        EXPECT_EQ(a1.counters().acquires, a1.counters().resident + a1.counters().hits +
                                              a1.counters().misses);
    }
    for (auto& d : c.dsm) {
        EXPECT_TRUE(d->status().ok());
        auto s = d->stats();
        EXPECT_GT(s.access.acquires, 0u);
        EXPECT_GT(s.fetches, 0u);
    }
}

INSTANTIATE_TEST_SUITE_P(DirectAndAssociative, ObjectDsmAssoc, ::testing::Values(1u, 4u, 8u, 12u, 16u));

// Access Many keeps a segment's bricks pinned; bricks of one direct-mapped set must not make it
// wait for its own pin (that would time out and return zeros).
TEST(ObjectDsm, AccessManySegmentWithBricksOfOneSetNeverWaitsForItself) {
    auto l = makeLayout({128, 64, 64});  // 4 x 2 x 2 bricks of 32^3
    ObjectDsmConfig cfg;
    cfg.assoc = 1;
    cfg.cacheBytes = l.bytesPerBrick();  // one slot: every remote brick maps to set 0
    cfg.fetchTimeout = std::chrono::milliseconds(2000);
    ObjCluster c(l, 2, cfg);
    ObjectDsm& d = *c.dsm[1];
    ObjectAccessMany<uint8_t> a(d);
    // One segment along x and back: four remote bricks in one set, each needed twice.
    std::vector<volume::CellCoord> cells;
    for (uint64_t x = 0; x + 1 < 128; ++x) cells.push_back({x, 3, 5});
    for (uint64_t x = 127; x-- > 0;) cells.push_back({x, 40, 40});
    std::vector<volume::CellCorners> out(cells.size());
    a.loadCells(cells.data(), cells.size(), out.data());
    uint64_t bad = 0;
    for (size_t i = 0; i < cells.size(); ++i)
        for (int k = 0; k < 8; ++k)
            if (out[i].v[k] != float(oracleValue(cells[i].x + (k >> 2 & 1), cells[i].y + (k >> 1 & 1),
                                                 cells[i].z + (k & 1))))
                ++bad;
    EXPECT_EQ(bad, 0u);
    EXPECT_TRUE(d.status().ok()) << d.status().message();
    EXPECT_EQ(d.stats().slotWaits, 0u);
    // Inside a segment a brick is acquired once; the same cells in one brick cost one acquire.
    ObjectAccessMany<uint8_t> b(d);
    std::vector<volume::CellCoord> inOne;
    for (uint64_t z = 0; z + 1 < 32; ++z) inOne.push_back({33, 1, z});
    std::vector<volume::CellCorners> o2(inOne.size());
    b.loadCells(inOne.data(), inOne.size(), o2.data());
    EXPECT_EQ(b.counters().acquires, 1u);
    // After the segment nothing stays pinned: the one slot can be replaced at once.
    ObjectAccess1<uint8_t> c1(d);
    EXPECT_EQ(c1.voxel(100, 60, 60), float(oracleValue(100, 60, 60)));
    EXPECT_EQ(c1.voxel(40, 1, 1), float(oracleValue(40, 1, 1)));
    EXPECT_EQ(d.stats().slotWaits, 0u);
}

// Two threads' Access Many segments over a tiny direct-mapped cache: a policy never waits for a
// slot while it holds a pin, so neither can wait for the other's (no timeout, no zero bricks).
TEST(ObjectDsm, AccessManyThreadsSharingATinyCacheNeverDeadlock) {
    auto l = makeLayout({128, 64, 64});
    ObjectDsmConfig cfg;
    cfg.assoc = 1;
    cfg.cacheBytes = 2 * l.bytesPerBrick();  // two sets
    cfg.fetchTimeout = std::chrono::milliseconds(2000);
    ObjCluster c(l, 2, cfg);
    ObjectDsm& d = *c.dsm[1];
    std::atomic<uint64_t> bad{0};
    auto work = [&](bool forward) {
        ObjectAccessMany<uint8_t> a(d);
        std::vector<volume::CellCoord> cells;
        std::vector<volume::CellCorners> out;
        for (uint64_t k = 0; k < 40; ++k) {
            const uint64_t y = (k * 7) % 63, z = (k * 13) % 63;
            cells.clear();
            for (uint64_t i = 0; i + 1 < 128; ++i)
                cells.push_back({forward ? i : 126 - i, y, (i / 8 + z) % 63});
            out.resize(cells.size());
            a.loadCells(cells.data(), cells.size(), out.data());
            for (size_t i = 0; i < cells.size(); ++i)
                for (int q = 0; q < 8; ++q)
                    if (out[i].v[q] != float(oracleValue(cells[i].x + (q >> 2 & 1),
                                                         cells[i].y + (q >> 1 & 1),
                                                         cells[i].z + (q & 1))))
                        ++bad;
        }
    };
    std::thread t1(work, true), t2(work, false);
    t1.join();
    t2.join();
    EXPECT_EQ(bad.load(), 0u);
    EXPECT_TRUE(d.status().ok()) << d.status().message();
    EXPECT_EQ(d.stats().failures, 0u);
}

TEST(ObjectDsm, DirectMappedSlotGeometry) {
    auto l = makeLayout({128, 64, 64});  // 16 bricks
    ObjectDsmConfig cfg;
    cfg.assoc = 4;
    cfg.cacheBytes = 10 * l.bytesPerBrick();  // 10 slots → 2 sets of 4
    ObjCluster c(l, 2, cfg);
    auto s = c.dsm[0]->stats();
    EXPECT_EQ(s.sets, 2u);
    EXPECT_EQ(s.slots, 8u);
}

TEST(ObjectDsm, APinnedBrickIsNeverReplaced) {
    auto l = makeLayout({128, 64, 64});  // 16 bricks; rank 0 owns the even ones
    ObjectDsmConfig cfg;
    cfg.assoc = 1;
    cfg.cacheBytes = 1 * l.bytesPerBrick();  // one slot: every remote brick maps to it
    cfg.fetchTimeout = std::chrono::milliseconds(3000);
    ObjCluster c(l, 2, cfg);
    ObjectDsm& d = *c.dsm[0];
    const uint64_t vpb = l.voxelsPerBrick();
    ObjectDsm::Pin p1 = d.acquire(1);
    ASSERT_NE(p1.slot, ObjectDsm::kResidentSlot);
    const uint8_t first = p1.data[0];
    std::atomic<bool> got{false};
    std::thread other([&] {
        ObjectDsm::Pin p3 = d.acquire(3);  // same (only) slot: must wait for p1's release
        got = true;
        const auto o = l.brickOrigin(3);
        EXPECT_EQ(float(p3.data[0]), float(oracleValue(o[0], o[1], o[2])));
        d.release(p3);
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    EXPECT_FALSE(got.load());
    EXPECT_EQ(p1.data[0], first);  // still brick 1's bytes
    const auto o1 = l.brickOrigin(1);
    EXPECT_EQ(float(p1.data[0]), float(oracleValue(o1[0], o1[1], o1[2])));
    d.release(p1);
    other.join();
    EXPECT_TRUE(got.load());
    EXPECT_GE(d.stats().slotWaits, 1u);
    EXPECT_TRUE(d.status().ok());
    (void)vpb;
}

TEST(ObjectDsm, ManyThreadsSharingFewSlotsStayCorrect) {
    auto l = makeLayout({96, 96, 64});
    for (unsigned assoc : {1u, 4u}) {
        ObjectDsmConfig cfg;
        cfg.assoc = assoc;
        cfg.cacheBytes = 4 * l.bytesPerBrick();
        ObjCluster c(l, 3, cfg);
        std::atomic<uint64_t> bad{0};
        std::vector<std::thread> ts;
        for (int t = 0; t < 6; ++t)
            ts.emplace_back([&, t] {
                ObjectAccess8<uint8_t> a(*c.dsm[0]);
                for (uint64_t x = uint64_t(t); x + 1 < 96; x += 5)
                    for (uint64_t y = 0; y + 1 < 96; y += 7)
                        for (uint64_t z = 0; z + 1 < 64; z += 3) {
                            volume::CellCorners cc;
                            a.loadCell(x, y, z, cc);
                            for (int k = 0; k < 8; ++k)
                                if (cc.v[k] != float(oracleValue(x + (k >> 2 & 1), y + (k >> 1 & 1), z + (k & 1))))
                                    ++bad;
                        }
            });
        for (auto& t : ts) t.join();
        EXPECT_EQ(bad.load(), 0u) << "assoc " << assoc;
        EXPECT_TRUE(c.dsm[0]->status().ok());
        auto s = c.dsm[0]->stats();
        EXPECT_GT(s.replacements, 0u);
        EXPECT_EQ(s.access.acquires, s.access.resident + s.access.hits + s.access.misses);
    }
}

TEST(ObjectDsm, LruKeepsTheRecentlyUsedWay) {
    auto l = makeLayout({256, 32, 32});  // 8 bricks in a row, rank 0 owns even ones (2 nodes)
    ObjectDsmConfig cfg;
    cfg.assoc = 2;
    cfg.cacheBytes = 2 * l.bytesPerBrick();  // one set of two ways
    ObjCluster c(l, 2, cfg);
    ObjectDsm& d = *c.dsm[0];
    AccessCounters k;
    d.release(d.acquire(1, &k));  // miss
    d.release(d.acquire(3, &k));  // miss
    d.release(d.acquire(1, &k));  // hit; 3 is now the LRU way
    d.release(d.acquire(5, &k));  // miss, replaces 3
    d.release(d.acquire(1, &k));  // hit
    d.release(d.acquire(3, &k));  // miss
    EXPECT_EQ(k.hits, 2u);
    EXPECT_EQ(k.misses, 4u);
}

TEST(ObjectDsm, BudgetSmallerThanOneSetIsRefused) {
    auto l = makeLayout({64, 32, 32});
    LocalTransportHub hub(2);
    auto src = makeOracleSource(l);
    auto map = OwnershipMap::create(OwnershipKind::kRoundRobin, l.numBricks(), 2).value();
    ObjectDsmConfig cfg;
    cfg.assoc = 4;
    cfg.cacheBytes = 3 * l.bytesPerBrick();
    auto d = ObjectDsm::create(l, map, 0, src.get(), hub.endpoint(0), cfg);
    ASSERT_FALSE(d.ok());
    EXPECT_NE(d.message().find("smaller than one set"), std::string::npos) << d.message();
}

TEST(ObjectDsm, OwnerGoneWithoutFallbackReportsTheBrickAndOwner) {
    auto l = makeLayout({64, 32, 32});
    ObjectDsmConfig cfg;
    cfg.fallbackToSource = false;
    ObjCluster c(l, 2, cfg);
    c.hub.setDown(1, true);
    ObjectAccessMany<uint8_t> a(*c.dsm[0]);
    EXPECT_EQ(a.voxel(40, 0, 0), 0.0f);
    Status s = c.dsm[0]->status();
    ASSERT_FALSE(s.ok());
    EXPECT_NE(s.message().find("brick 1 owned by rank 1"), std::string::npos) << s.message();
    c.hub.setDown(1, false);
}

// docs/dsm.md "Failures": the zeros a failed miss returns are for that one pin only. Every later
// acquire of the brick fails again (and says so through the read mark) instead of hitting a
// zero-filled slot as if it held the brick, through every access pattern and associativity.
template <typename Access>
void expectEveryReadOfALostBrickIsCaught(ObjectDsm& d) {
    Access a(d);
    volume::CellCorners c{};
    const volume::CellCoord cell{40, 3, 3};  // inside brick 1 (owned by the lost rank 1)
    for (int round = 0; round < 3; ++round) {
        const uint64_t failuresBefore = d.stats().failures;
        const ReadMark m = d.readMark();
        a.loadCells(&cell, 1, &c);
        a.flush();
        EXPECT_EQ(c.v[0], 0.0f);
        EXPECT_FALSE(d.readsClean(m)) << "round " << round << ": zeros read as the volume";
        EXPECT_GT(d.stats().failures, failuresBefore) << "round " << round;
    }
    // The owned brick stays readable, and clean.
    const ReadMark m = d.readMark();
    const volume::CellCoord own{3, 3, 3};
    a.loadCells(&own, 1, &c);
    a.flush();
    EXPECT_EQ(c.v[0], float(oracleValue(3, 3, 3)));
    EXPECT_TRUE(d.readsClean(m));
}

TEST(ObjectDsm, AZeroFilledSlotIsNeverReadAsDataAgain) {
    auto l = makeLayout({96, 32, 32});  // 3 bricks: ranks 0 and 1 (round-robin), 0 owns 0 and 2
    for (unsigned assoc : {1u, 4u}) {
        ObjectDsmConfig cfg;
        cfg.fallbackToSource = false;
        cfg.assoc = assoc;
        cfg.cacheBytes = 4 * l.bytesPerBrick();
        ObjCluster c(l, 2, cfg);
        ASSERT_EQ(c.dsm.size(), 2u);
        c.hub.setDown(1, true);
        SCOPED_TRACE("assoc " + std::to_string(assoc));
        expectEveryReadOfALostBrickIsCaught<ObjectAccess1<uint8_t>>(*c.dsm[0]);
        expectEveryReadOfALostBrickIsCaught<ObjectAccess8<uint8_t>>(*c.dsm[0]);
        expectEveryReadOfALostBrickIsCaught<ObjectAccessMany<uint8_t>>(*c.dsm[0]);
        c.hub.setDown(1, false);
    }
}

TEST(OwnershipMap, RoundRobinAndSlabCoverEveryBrickOnce) {
    for (auto kind : {OwnershipKind::kRoundRobin, OwnershipKind::kSlab}) {
        auto m = OwnershipMap::create(kind, 103, 4, 1).value();
        std::vector<int> seen(103, 0);
        uint64_t total = 0;
        for (int r = 0; r < 6; ++r) {
            auto bricks = m.ownedBricks(r);
            EXPECT_EQ(bricks.size(), m.ownedCount(r));
            total += bricks.size();
            for (size_t i = 0; i < bricks.size(); ++i) {
                EXPECT_EQ(m.owner(bricks[i]), r);
                EXPECT_EQ(m.localIndex(bricks[i]), i);
                ++seen[bricks[i]];
            }
        }
        EXPECT_EQ(total, 103u);
        for (int s : seen) EXPECT_EQ(s, 1);
        EXPECT_EQ(m.ownedCount(0), 0u);  // rank 0 (the supervisor) owns nothing
    }
}

}  // namespace
}  // namespace vmdsm::dsm
