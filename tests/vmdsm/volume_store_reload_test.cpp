// VolumeStore::reload (the cluster's timestep change, cluster/timestep_change.h): after a reload
// every voxel read through any rank's store is the new source's, in every mode — remote bricks
// or pages cached before are dropped (page DSM: MADV_DONTNEED / hole punch, they fault again;
// object DSM: every slot invalidated), owned bricks are refilled; a source of another layout is
// refused and changes nothing; ProceduralBrickSource::atTimestep gives the other timestep's bytes.
#include <gtest/gtest.h>

#include <vector>

#include "test_volumes.h"
#include "volume_store_test_util.h"
#include "vmdsm/local_transport.h"
#include "vmdsm/procedural_source.h"
#include "vmdsm/userfaultfd.h"
#include "vmdsm/volume_store.h"
#include "volume/procedural.h"

namespace vmdsm::dsm {
namespace {

using testing::makeLayout;
using testing::makeOracleSource;

DsmOptions parse(std::vector<std::string> args) { return testing::parseDsmOptions(args); }

double otherValue(uint64_t x, uint64_t y, uint64_t z) {
    return double((x * 3 + y * 5 + z * 17 + 101) & 0xff);
}

// Every voxel of the volume as rank `r`'s store sees it.
std::vector<uint8_t> readAll(const VolumeStore& s, const volume::Dims3& d) {
    std::vector<uint8_t> out;
    out.reserve(d[0] * d[1] * d[2]);
    visitAccess<uint8_t>(s, [&](auto makeAccess) {
        auto a = makeAccess();
        for (uint64_t z = 0; z < d[2]; ++z)
            for (uint64_t y = 0; y < d[1]; ++y)
                for (uint64_t x = 0; x < d[0]; ++x) out.push_back(uint8_t(a.voxel(x, y, z)));
        if constexpr (requires { a.flush(); }) a.flush();
    });
    return out;
}

std::vector<uint8_t> expected(double (*f)(uint64_t, uint64_t, uint64_t), const volume::Dims3& d) {
    std::vector<uint8_t> out;
    for (uint64_t z = 0; z < d[2]; ++z)
        for (uint64_t y = 0; y < d[1]; ++y)
            for (uint64_t x = 0; x < d[0]; ++x) out.push_back(uint8_t(f(x, y, z)));
    return out;
}

TEST(VolumeStoreReload, EveryModeServesTheNewSourceEverywhere) {
    const volume::Dims3 dims{40, 36, 70};
    auto l = makeLayout(dims);
    auto a = makeOracleSource(l);
    auto b = makeVoxelFunctionSource(l, otherValue, "other");
    const auto wantA = expected(testing::oracleValue, dims);
    const auto wantB = expected(otherValue, dims);
    ASSERT_NE(wantA, wantB);
    const bool haveUffd = uffd::unavailableReason().empty();
    int modes = 0;
    for (std::vector<std::string> args :
         {std::vector<std::string>{"--dsm", "replicated"},
          {"--dsm", "page", "--cache-bytes", "1M"},
          {"--dsm", "page", "--page", "4k", "--cache-bytes", "64k"},  // evicting while reading
          {"--dsm", "page", "--page-resolve", "continue", "--cache-bytes", "1M"},
          {"--dsm", "object", "--access", "many", "--cache-bytes", "1M"},
          {"--dsm", "object", "--access", "1", "--assoc", "4", "--cache-bytes", "128k"}}) {
        const std::string name = args[1] + (args.size() > 2 ? " " + args[2] + " " + args[3] : "");
        if (args[1] == "page" && !haveUffd) continue;
        ++modes;
        LocalTransportHub hub(3);
        auto made = testing::makeStores(parse(args), l, *a, hub);
        ASSERT_TRUE(made.ok()) << name << ": " << made.message();
        std::vector<std::unique_ptr<VolumeStore>> stores = std::move(*made);
        // Timestep "A" everywhere (rank 0 fetches and caches the others' bricks).
        EXPECT_EQ(readAll(*stores[0], dims), wantA) << name;
        EXPECT_EQ(readAll(*stores[2], dims), wantA) << name;
        if (PageDsm* p = stores[0]->page()) {
            EXPECT_GT(p->stats().cachedBytes, 0u) << name;
        }
        // Every rank switches to "B" (between frames: nothing reads meanwhile).
        for (auto& s : stores) {
            Status st = s->reload(*b);
            ASSERT_TRUE(st.ok()) << name << ": " << st.message();
        }
        if (PageDsm* p = stores[0]->page()) {
            EXPECT_EQ(p->stats().cachedBytes, 0u) << name << ": cached pages survived";
            EXPECT_FALSE(p->isResident(l.bytesPerBrick() * 1)) << name;  // brick 1: rank 1's
            EXPECT_TRUE(p->isResident(0)) << name;                         // brick 0: its own
        }
        for (int r : {0, 1, 2}) {
            EXPECT_EQ(readAll(*stores[size_t(r)], dims), wantB) << name << " rank " << r;
        }
        // And back: the cache holds B now; a reload to A must drop it again.
        for (auto& s : stores) ASSERT_TRUE(s->reload(*a).ok()) << name;
        EXPECT_EQ(readAll(*stores[1], dims), wantA) << name;
        for (auto& s : stores) {
            EXPECT_TRUE(s->status().ok()) << name << ": " << s->status().message();
        }
    }
    EXPECT_GE(modes, 3);
}

TEST(VolumeStoreReload, ASourceOfAnotherLayoutIsRefusedAndChangesNothing) {
    const volume::Dims3 dims{40, 36, 70};
    auto l = makeLayout(dims);
    auto a = makeOracleSource(l);
    auto other = makeOracleSource(makeLayout({40, 36, 200}));
    const bool haveUffd = uffd::unavailableReason().empty();
    for (std::string mode : {"replicated", "page", "object"}) {
        if (mode == "page" && !haveUffd) continue;
        LocalTransportHub hub(1);
        StoreContext ctx;
        ctx.layout = &l;
        ctx.source = a.get();
        ctx.transport = &hub.endpoint(0);
        auto s = VolumeStore::create(parse({"--dsm", mode, "--cache-bytes", "1M"}), ctx);
        ASSERT_TRUE(s.ok()) << s.message();
        Status st = (*s)->reload(*other);
        ASSERT_FALSE(st.ok()) << mode;
        EXPECT_NE(st.message().find("layout"), std::string::npos) << st.message();
        EXPECT_EQ(readAll(**s, dims), expected(testing::oracleValue, dims)) << mode;
    }
}

TEST(ProceduralSource, AtTimestepGivesThatTimestepsBricks) {
    volume::GenSpec g;
    g.kind = "rm";
    g.dims = {32, 32, 32};
    g.timestep = 0;
    auto t0 = ProceduralBrickSource::create(g);
    ASSERT_TRUE(t0.ok()) << t0.message();
    g.timestep = 270;
    auto direct = ProceduralBrickSource::create(g);
    ASSERT_TRUE(direct.ok()) << direct.message();
    auto switched = (*t0)->atTimestep(270);
    ASSERT_TRUE(switched.ok()) << switched.message();
    EXPECT_EQ((*switched)->volume().spec().timestep, 270);
    const uint64_t bpb = (*t0)->layout().bytesPerBrick();
    std::vector<uint8_t> x(bpb), y(bpb), z(bpb);
    bool anyDiffers = false;
    for (uint64_t b = 0; b < (*t0)->layout().numBricks(); ++b) {
        ASSERT_TRUE((*switched)->fillBrick(b, x.data()).ok());
        ASSERT_TRUE((*direct)->fillBrick(b, y.data()).ok());
        ASSERT_TRUE((*t0)->fillBrick(b, z.data()).ok());
        EXPECT_EQ(x, y) << "brick " << b;
        anyDiffers |= x != z;
    }
    EXPECT_TRUE(anyDiffers) << "timesteps 0 and 270 gave the same volume";
}

}  // namespace
}  // namespace vmdsm::dsm
