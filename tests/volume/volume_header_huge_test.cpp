// VolumeHeader::fromJson (volume/volume_header.h): a .vmdsm header that claims a huge volume over
// a small file is refused at once. It used to build the whole BrickLayout of its dims to check
// 'data_bytes', whose per-axis tables are as long as the dims, before the file's size was
// compared: seconds and hundreds of MiB for a header of a few hundred bytes (the slowest inputs
// of the volume_header fuzz harness).
#include <gtest/gtest.h>

#include <chrono>
#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "testutil/files.h"
#include "volume/bricked_volume.h"
#include "volume/volume_header.h"

namespace vmdsm::volume {
namespace {

TEST(VolumeHeaderClaims, HugeDimsOverASmallFileAreRefusedAtOnce) {
    // A real header (a fuzz seed: a flag byte, then the JSON), its dims made huge: each axis
    // and the product within BrickLayout's limits.
    const std::string seed = testutil::readFile(std::string(VMDSM_SOURCE_DIR) +
                                                "/tests/fuzz/corpus/volume_header/uint8_padded");
    ASSERT_GT(seed.size(), 100u);
    nlohmann::json j = nlohmann::json::parse(seed.substr(1));
    j["dims"] = {16000000, 4000000, 1};
    const std::string text = j.dump();
    std::string file(kMagic, sizeof kMagic);
    const uint64_t len = text.size();
    file.append(reinterpret_cast<const char*>(&len), 8);
    file += text;
    const auto dir = testutil::freshTestDirectory("vmdsm-header-huge");
    const std::string path = (dir / "huge.vmdsm").string();
    testutil::writeFile(path, file);
    const auto t0 = std::chrono::steady_clock::now();
    auto h = BrickedVolume::readHeader(path);
    auto v = BrickedVolume::open(path);
    const auto took = std::chrono::steady_clock::now() - t0;
    ASSERT_FALSE(h.ok());
    ASSERT_FALSE(v.ok());
    EXPECT_NE(h.message().find("'data_bytes'"), std::string::npos) << h.message();
    EXPECT_NE(h.message().find("huge.vmdsm"), std::string::npos) << h.message();
    // Arithmetic only: microseconds. With the tables it took seconds (Release).
    EXPECT_LT(took, std::chrono::milliseconds(200)) << h.message();
    std::filesystem::remove_all(dir);
}

TEST(VolumeHeaderClaims, TotalBytesForIsTheLayoutsTotalBytes) {
    for (const Dims3 d : {Dims3{1, 1, 1}, Dims3{20, 17, 9}, Dims3{33, 64, 65}, Dims3{257, 3, 100}})
        for (const BrickShape s : {BrickShape{}, BrickShape{1, 1, 1}, BrickShape{8, 4, 8}})
            for (VoxelType t : {VoxelType::kUint8, VoxelType::kFloat32}) {
                auto l = BrickLayout::create(d, t, s);
                ASSERT_TRUE(l.ok()) << l.message();
                EXPECT_EQ(BrickLayout::totalBytesFor(d, t, s), l->totalBytes());
            }
}

}  // namespace
}  // namespace vmdsm::volume
