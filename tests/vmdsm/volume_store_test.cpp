#include "vmdsm/volume_store.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <string>
#include <vector>

#include "test_volumes.h"
#include "volume_store_test_util.h"
#include "vmdsm/local_transport.h"
#include "vmdsm/userfaultfd.h"

namespace vmdsm::dsm {
namespace {

using testing::makeLayout;
using testing::makeOracleSource;
using testing::oracleValue;

DsmOptions parse(std::vector<std::string> args) { return testing::parseDsmOptions(args); }

TEST(DsmOptions, ParsesEveryFlag) {
    DsmOptions o = parse({"--dsm", "object", "--page", "4k", "--cache-bytes", "64M", "--assoc", "8",
                          "--access", "8", "--ownership", "slab", "--handler-cpus", "0,1",
                          "--fetch-timeout-ms", "250", "--no-fallback", "--page-resolve", "continue"});
    EXPECT_EQ(o.mode, DsmMode::kObject);
    EXPECT_EQ(o.unitBytes, 4096u);
    EXPECT_EQ(o.cacheBytes, uint64_t(64) << 20);
    EXPECT_EQ(o.assoc, 8u);
    EXPECT_EQ(o.access, AccessPattern::kEight);
    EXPECT_EQ(o.ownership, OwnershipKind::kSlab);
    EXPECT_EQ(o.handlerCpus, (std::vector<int>{0, 1}));
    EXPECT_EQ(o.fetchTimeout.count(), 250);
    EXPECT_FALSE(o.fallbackToSource);
    EXPECT_EQ(o.resolve, PageDsmConfig::Resolve::kContinue);
    EXPECT_TRUE(o.validate().ok());
}

TEST(DsmOptions, RejectsBadValues) {
    EXPECT_THROW(parse({"--dsm", "shared"}), CLI::ParseError);
    EXPECT_THROW(parse({"--page", "8k"}), CLI::ParseError);
    EXPECT_THROW(parse({"--cache-bytes", "lots"}), CLI::ParseError);
    EXPECT_THROW(parse({"--access", "2"}), CLI::ParseError);
    auto l = makeLayout({64, 64, 64});
    DsmOptions o = parse({"--dsm", "page", "--cache-bytes", "16k"});
    Status s = o.validateFor(l);
    ASSERT_FALSE(s.ok());
    EXPECT_NE(s.message().find("smaller than one 32 KiB unit"), std::string::npos) << s.message();
}

TEST(DsmOptions, ByteSizes) {
    EXPECT_EQ(parseByteSize("4096").value(), 4096u);
    EXPECT_EQ(parseByteSize("32k").value(), 32768u);
    EXPECT_EQ(parseByteSize("1.5G").value(), uint64_t(1.5 * double(1ull << 30)));
    EXPECT_EQ(parseByteSize("256MiB").value(), uint64_t(256) << 20);
    EXPECT_EQ(parseByteSize("2MB").value(), uint64_t(2) << 20);
    EXPECT_FALSE(parseByteSize("-1").ok());
    EXPECT_FALSE(parseByteSize("k").ok());
}

// The three modes (and every object access pattern) read the oracle's value at every voxel they
// are asked for, so they are also bit-identical to each other. Page mode needs userfaultfd: where
// the kernel refuses it, the test says so (a recorded property and a line in the output) and
// checks the other modes.
TEST(VolumeStore, AllModesReadIdenticalVoxels) {
    const volume::Dims3 dims{50, 70, 45};
    auto l = makeLayout(dims);
    auto src = makeOracleSource(l);
    const std::string noUffd = uffd::unavailableReason();
    if (!noUffd.empty()) {
        RecordProperty("page_mode", "skipped: " + noUffd);
        std::printf("[   NOTE   ] page mode skipped, userfaultfd is unavailable: %s\n",
                    noUffd.c_str());
    }
    // The cells and voxels read below, in the order they are read, and the oracle's values there.
    std::vector<float> want;
    for (uint64_t x = 0; x + 1 < dims[0]; x += 3)
        for (uint64_t y = 0; y + 1 < dims[1]; y += 2) {
            for (uint64_t z = 0; z + 1 < dims[2]; ++z)
                for (int k = 0; k < 8; ++k)  // corner k is (x + bit 2, y + bit 1, z + bit 0)
                    want.push_back(
                        float(oracleValue(x + (k >> 2 & 1), y + (k >> 1 & 1), z + (k & 1))));
            want.push_back(float(oracleValue(x, y, 7)));
        }
    std::vector<std::vector<float>> results;
    std::vector<std::string> names;
    for (std::string mode : {"replicated", "page", "object"}) {
        if (mode == "page" && !noUffd.empty()) continue;
        for (std::string access : {"1", "8", "many"}) {
            if (mode != "object" && access != "many") continue;
            LocalTransportHub hub(2);
            auto made = testing::makeStores(
                parse({"--dsm", mode, "--access", access, "--cache-bytes", "128k"}), l, *src, hub);
            ASSERT_TRUE(made.ok()) << made.message();
            std::vector<std::unique_ptr<VolumeStore>> stores = std::move(*made);
            std::vector<float> vals;
            visitAccess<uint8_t>(*stores[0], [&](auto makeAccess) {
                auto a = makeAccess();
                std::vector<volume::CellCoord> cells;
                for (uint64_t x = 0; x + 1 < dims[0]; x += 3)
                    for (uint64_t y = 0; y + 1 < dims[1]; y += 2) {
                        cells.clear();
                        for (uint64_t z = 0; z + 1 < dims[2]; ++z) cells.push_back({x, y, z});
                        std::vector<volume::CellCorners> out(cells.size());
                        a.loadCells(cells.data(), cells.size(), out.data());
                        for (auto& c : out) vals.insert(vals.end(), c.v, c.v + 8);
                        vals.push_back(a.voxel(x, y, 7));
                    }
            });
            EXPECT_TRUE(stores[0]->status().ok());
            EXPECT_FALSE(stores[0]->statsSummary().empty());
            const std::string name = mode + "/" + access;
            ASSERT_EQ(vals.size(), want.size()) << name;
            size_t bad = 0;
            for (size_t i = 0; i < vals.size(); ++i)
                if (vals[i] != want[i] && bad++ < 5)
                    ADD_FAILURE() << name << ": value " << i << " is " << vals[i]
                                  << ", the oracle says " << want[i];
            EXPECT_EQ(bad, 0u) << name << " differs from the oracle";
            results.push_back(std::move(vals));
            names.push_back(name);
        }
    }
    ASSERT_GE(results.size(), 4u);
    for (size_t i = 1; i < results.size(); ++i)
        EXPECT_TRUE(results[i] == results[0]) << names[i] << " differs from " << names[0];
}

}  // namespace
}  // namespace vmdsm::dsm
