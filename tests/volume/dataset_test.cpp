#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include "import_test_util.h"
#include "volume/bricked_volume.h"
#include "volume/dataset_writer.h"

namespace vmdsm::volume {
namespace {

namespace fs = std::filesystem;

// One directory for this file's tests, removed with everything in it when the program exits.
fs::path tempDir() {
    static const testutil::TempDir dir;
    return dir.path();
}

// Writes a dataset whose voxel (x,y,z) = f(x,y,z), clamping into the padding.
template <typename T, typename F>
Result<VolumeHeader> writeDataset(const std::string& path, Dims3 dims, F f, MacrocellParams mp = {}) {
    auto l = BrickLayout::create(dims, voxelTypeOf<T>());
    if (!l) return l.error();
    DatasetInfo info;
    info.macrocell = mp;
    auto w = DatasetWriter::create(path, *l, info);
    if (!w) return w.error();
    std::vector<T> brick(l->voxelsPerBrick());
    for (uint64_t b = 0; b < l->numBricks(); ++b) {
        Dims3 o = l->brickOrigin(b);
        for (uint64_t x = 0; x < l->brickEdge(); ++x)
            for (uint64_t y = 0; y < l->brickEdge(); ++y)
                for (uint64_t z = 0; z < l->brickEdge(); ++z) {
                    uint64_t gx = std::min(o[0] + x, dims[0] - 1), gy = std::min(o[1] + y, dims[1] - 1),
                             gz = std::min(o[2] + z, dims[2] - 1);
                    brick[l->localIndex(x, y, z)] = f(gx, gy, gz);
                }
        VMDSM_TRY((*w)->writeBrick(b, brick.data()));
    }
    return (*w)->commit(2);
}

TEST(Dataset, RoundTripAndMacrocellsEqualBruteForce) {
    const auto dir = tempDir();
    for (Dims3 dims : {Dims3{1, 1, 1}, Dims3{2, 2, 2}, Dims3{17, 33, 65}, Dims3{40, 9, 70}}) {
        const std::string path = (dir / "a.vmdsm").string();
        std::mt19937 rng(uint32_t(dims[0] * 7 + dims[2]));
        std::vector<int16_t> ref(dims[0] * dims[1] * dims[2]);
        for (auto& v : ref) v = int16_t(int(rng() % 2000) - 1000);
        auto at = [&](uint64_t x, uint64_t y, uint64_t z) {
            return ref[(x * dims[1] + y) * dims[2] + z];
        };
        auto h = writeDataset<int16_t>(path, dims, at, MacrocellParams{3, 2});
        ASSERT_TRUE(h.ok()) << h.message();
        auto vol = BrickedVolume::open(path);
        ASSERT_TRUE(vol.ok()) << vol.message();
        for (uint64_t x = 0; x < dims[0]; ++x)
            for (uint64_t y = 0; y < dims[1]; ++y)
                for (uint64_t z = 0; z < dims[2]; ++z)
                    ASSERT_EQ(vol->voxel(x, y, z), at(x, y, z));
        auto brute = MacrocellGrid::buildFrom(dims, MacrocellParams{3, 2},
                                              [&](uint64_t x, uint64_t y, uint64_t z) {
                                                  return float(at(x, y, z));
                                              });
        const auto& g = vol->macrocells();
        ASSERT_EQ(g.numLevels(), brute.numLevels());
        for (int lv = 0; lv < g.numLevels(); ++lv) {
            ASSERT_EQ(g.level(lv).size(), brute.level(lv).size());
            for (size_t i = 0; i < g.level(lv).size(); ++i) {
                EXPECT_EQ(g.level(lv)[i].min, brute.level(lv)[i].min);
                EXPECT_EQ(g.level(lv)[i].max, brute.level(lv)[i].max);
            }
        }
    }
}

}  // namespace
}  // namespace vmdsm::volume

namespace vmdsm::volume {
namespace {

TEST(Dataset, ValueRangeIsOverRealVoxels) {
    const std::string path = (tempDir() / "r.vmdsm").string();
    auto h = writeDataset<float>(path, {5, 6, 7}, [](uint64_t x, uint64_t y, uint64_t z) {
        return float(x) - float(y) * 0.5f + float(z) * 0.25f;
    });
    ASSERT_TRUE(h.ok()) << h.message();
    EXPECT_FLOAT_EQ(h->valueMin, -2.5f);
    EXPECT_FLOAT_EQ(h->valueMax, 4.0f + 1.5f);
}

TEST(Dataset, RejectsTruncatedAndForeignFiles) {
    const auto dir = tempDir();
    const std::string path = (dir / "t.vmdsm").string();
    ASSERT_TRUE(writeDataset<uint8_t>(path, {20, 20, 20}, [](auto x, auto, auto) { return uint8_t(x); }).ok());
    fs::resize_file(path, fs::file_size(path) - 1);
    auto v = BrickedVolume::open(path);
    ASSERT_FALSE(v.ok());
    EXPECT_NE(v.message().find(path), std::string::npos);
    EXPECT_NE(v.message().find("truncated"), std::string::npos) << v.message();
    { std::ofstream(path) << "hello world, not a volume"; }
    v = BrickedVolume::open(path);
    ASSERT_FALSE(v.ok());
    EXPECT_NE(v.message().find("magic"), std::string::npos) << v.message();
    v = BrickedVolume::open((dir / "missing.vmdsm").string());
    ASSERT_FALSE(v.ok());
    EXPECT_NE(v.message().find("No such file"), std::string::npos) << v.message();
}

TEST(Dataset, FailedWriteLeavesNothingBehind) {
    const auto dir = tempDir() / "fail";
    fs::create_directories(dir);
    const std::string path = (dir / "x.vmdsm").string();
    {
        auto l = BrickLayout::create({40, 40, 40}, VoxelType::kUint8);
        auto w = DatasetWriter::create(path, *l, {});
        ASSERT_TRUE(w.ok());
        std::vector<uint8_t> b(l->bytesPerBrick(), 7);
        ASSERT_TRUE((*w)->writeBrick(0, b.data()).ok());
        EXPECT_FALSE((*w)->writeBrick(l->numBricks(), b.data()).ok());
        // destroyed without commit
    }
    EXPECT_TRUE(fs::is_empty(dir)) << "temporary file left behind";
    auto bad = DatasetWriter::create((dir / "no/such/dir/x.vmdsm").string(),
                                     *BrickLayout::create({4, 4, 4}, VoxelType::kUint8), {});
    ASSERT_FALSE(bad.ok());
    EXPECT_NE(bad.message().find("does not exist"), std::string::npos) << bad.message();
}

}  // namespace
}  // namespace vmdsm::volume
