// The replicated store maps a dataset file (shared with every process on the machine through the
// page cache) and copies a generator's bricks; either way data() holds the volume's bytes.
#include "vmdsm/replicated_store.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "test_volumes.h"
#include "testutil/files.h"
#include "volume/dataset_writer.h"

namespace vmdsm::dsm {
namespace {

using testing::makeLayout;
using testing::makeOracleSource;

// The file (by path) that backs the mapping holding `p` in this process, "" for anonymous memory.
std::string mappingFileOf(const void* p) {
    std::ifstream maps("/proc/self/maps");
    const auto a = reinterpret_cast<uintptr_t>(p);
    for (std::string line; std::getline(maps, line);) {
        unsigned long lo = 0, hi = 0;
        if (std::sscanf(line.c_str(), "%lx-%lx", &lo, &hi) != 2 || a < lo || a >= hi) continue;
        const size_t slash = line.find('/');
        return slash == std::string::npos ? std::string() : line.substr(slash);
    }
    return "?";  // not mapped at all
}

// Writes the oracle volume of `layout` as a dataset file at `path`.
void writeOracleFile(const volume::BrickLayout& layout, const std::string& path) {
    auto src = makeOracleSource(layout);
    auto w = volume::DatasetWriter::create(path, layout, volume::DatasetInfo{});
    ASSERT_TRUE(w.ok()) << w.message();
    std::vector<uint8_t> brick(layout.bytesPerBrick());
    for (uint64_t b = 0; b < layout.numBricks(); ++b) {
        ASSERT_TRUE(src->fillBrick(b, brick.data()).ok());
        ASSERT_TRUE((*w)->writeBrick(b, brick.data()).ok());
    }
    auto h = (*w)->commit(1);
    ASSERT_TRUE(h.ok()) << h.message();
}

void expectSameBytes(const ReplicatedStore& s, const BrickSource& src) {
    const uint64_t bpb = s.layout().bytesPerBrick();
    std::vector<uint8_t> brick(bpb);
    for (uint64_t b = 0; b < s.layout().numBricks(); ++b) {
        ASSERT_TRUE(src.fillBrick(b, brick.data()).ok());
        ASSERT_EQ(std::memcmp(s.data() + b * bpb, brick.data(), bpb), 0) << "brick " << b;
    }
}

TEST(ReplicatedStore, MapsADatasetFileInsteadOfCopyingIt) {
    testutil::TempDir dir;
    const auto layout = makeLayout({45, 38, 29}, volume::VoxelType::kUint16);
    const std::string path = dir.file("v.vmdsm");
    writeOracleFile(layout, path);
    auto file = FileBrickSource::open(path);
    ASSERT_TRUE(file.ok()) << file.message();
    ASSERT_TRUE((*file)->fileExtent().has_value());

    auto s = ReplicatedStore::create(**file, 2);
    ASSERT_TRUE(s.ok()) << s.message();
    EXPECT_TRUE((*s)->fileMapped());
    EXPECT_EQ(mappingFileOf((*s)->data()), path);  // the file's pages, not a copy
    expectSameBytes(**s, **file);
    auto oracle = makeOracleSource(layout);
    expectSameBytes(**s, *oracle);
}

TEST(ReplicatedStore, CopiesAGeneratorAndSwitchesBetweenMappingAndCopyOnReload) {
    testutil::TempDir dir;
    const auto layout = makeLayout({33, 20, 17});
    const std::string path = dir.file("v.vmdsm");
    writeOracleFile(layout, path);
    auto file = FileBrickSource::open(path);
    ASSERT_TRUE(file.ok()) << file.message();
    auto gen = makeVoxelFunctionSource(
        layout, [](uint64_t x, uint64_t y, uint64_t z) { return double((x + 2 * y + 3 * z) % 251); },
        "sum");

    auto s = ReplicatedStore::create(*gen, 2);
    ASSERT_TRUE(s.ok()) << s.message();
    EXPECT_FALSE((*s)->fileMapped());
    EXPECT_EQ(mappingFileOf((*s)->data()), "");  // anonymous memory
    expectSameBytes(**s, *gen);

    ASSERT_TRUE((*s)->reload(**file, 2).ok());  // generator → file: mapped
    EXPECT_TRUE((*s)->fileMapped());
    EXPECT_EQ(mappingFileOf((*s)->data()), path);
    expectSameBytes(**s, **file);

    ASSERT_TRUE((*s)->reload(*gen, 2).ok());  // file → generator: a copy again
    EXPECT_FALSE((*s)->fileMapped());
    expectSameBytes(**s, *gen);
}

// Render threads hold data() across a timestep change (volume::PointerAccess made once per
// thread), so a reload maps the next file, or fills a copy, at the same address.
TEST(ReplicatedStore, AReloadKeepsTheAddressOfTheVolume) {
    testutil::TempDir dir;
    const auto layout = makeLayout({33, 20, 17});
    writeOracleFile(layout, dir.file("a.vmdsm"));
    auto a = FileBrickSource::open(dir.file("a.vmdsm"));
    ASSERT_TRUE(a.ok()) << a.message();
    auto gen = makeVoxelFunctionSource(
        layout, [](uint64_t x, uint64_t y, uint64_t z) { return double((x * y + z) % 199); }, "b");
    {  // a second file with other voxels
        auto w = volume::DatasetWriter::create(dir.file("b.vmdsm"), layout, volume::DatasetInfo{});
        ASSERT_TRUE(w.ok()) << w.message();
        std::vector<uint8_t> brick(layout.bytesPerBrick());
        for (uint64_t b = 0; b < layout.numBricks(); ++b) {
            ASSERT_TRUE(gen->fillBrick(b, brick.data()).ok());
            ASSERT_TRUE((*w)->writeBrick(b, brick.data()).ok());
        }
        ASSERT_TRUE((*w)->commit(1).ok());
    }
    auto b = FileBrickSource::open(dir.file("b.vmdsm"));
    ASSERT_TRUE(b.ok()) << b.message();
    auto s = ReplicatedStore::create(**a, 1);
    ASSERT_TRUE(s.ok()) << s.message();
    const uint8_t* at = (*s)->data();
    ASSERT_TRUE((*s)->reload(**b, 1).ok());  // file → file
    EXPECT_EQ((*s)->data(), at);
    EXPECT_EQ(mappingFileOf(at), dir.file("b.vmdsm"));
    expectSameBytes(**s, **b);
    ASSERT_TRUE((*s)->reload(*gen, 1).ok());  // file → copy
    EXPECT_EQ((*s)->data(), at);
    expectSameBytes(**s, *gen);
    ASSERT_TRUE((*s)->reload(**a, 1).ok());  // copy → file
    EXPECT_EQ((*s)->data(), at);
    expectSameBytes(**s, **a);
}

}  // namespace
}  // namespace vmdsm::dsm
