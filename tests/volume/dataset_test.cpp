#include <gtest/gtest.h>
#include <unistd.h>
#include <zlib.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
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

// Rewrites the JSON header of a dataset in place after `edit` (zeros fill the old length), and,
// if `reseal`, with a checksum that matches the edited header, so that the layout checks behind
// the checksum are the ones tested.
template <typename Edit>
void editHeader(const std::string& path, Edit edit, bool reseal) {
    std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
    ASSERT_TRUE(f.good()) << path;
    char head[16];
    f.read(head, 16);
    uint64_t len;
    std::memcpy(&len, head + 8, 8);
    std::string text(len, '\0');
    f.read(text.data(), std::streamsize(len));
    nlohmann::json j = nlohmann::json::parse(text);
    ASSERT_TRUE(j.contains(VolumeHeader::kChecksumKey)) << "the writer stores a header checksum";
    edit(j);
    if (reseal) {
        // The checksum is the CRC-32 (zlib) of the compact text of every other field, in hex.
        nlohmann::json rest = j;
        rest.erase(VolumeHeader::kChecksumKey);
        const std::string t = rest.dump();
        char hex[9];
        std::snprintf(hex, sizeof hex, "%08lx",
                      ::crc32(::crc32(0L, Z_NULL, 0), reinterpret_cast<const Bytef*>(t.data()),
                              uInt(t.size())));
        j[VolumeHeader::kChecksumKey] = std::string(hex);
    }
    const std::string out = j.dump(2);
    ASSERT_LT(out.size(), kHeaderReserve - 16);
    const uint64_t newLen = out.size();
    std::memcpy(head + 8, &newLen, 8);
    f.seekp(0);
    f.write(head, 16);
    f.write(out.data(), std::streamsize(out.size()));
    if (out.size() < len) {
        const std::string zeros(len - out.size(), '\0');
        f.write(zeros.data(), std::streamsize(zeros.size()));
    }
    ASSERT_TRUE(f.good());
}

TEST(Dataset, HeaderOffsetsLengthsAndChecksumAreChecked) {
    const auto dir = tempDir();
    const std::string path = (dir / "h.vmdsm").string();
    auto make = [&] {
        ASSERT_TRUE(writeDataset<uint8_t>(path, {40, 40, 40}, [](auto x, auto, auto) {
                        return uint8_t(x);
                    }).ok());
    };
    auto expectRefused = [&](const char* what, std::initializer_list<const char*> words) {
        auto v = BrickedVolume::open(path);
        ASSERT_FALSE(v.ok()) << what << ": accepted";
        EXPECT_NE(v.message().find(path), std::string::npos) << v.message();
        for (const char* w : words)
            EXPECT_NE(v.message().find(w), std::string::npos) << what << ": " << v.message();
    };
    make();
    ASSERT_TRUE(BrickedVolume::open(path).ok());
    EXPECT_TRUE(BrickedVolume::open(path)->header().hasChecksum);

    // The bricks moved into the header's reserved pages: the macrocells no longer follow them.
    editHeader(path, [](nlohmann::json& j) { j["data_offset"] = 4096; }, true);
    expectRefused("data_offset 4096", {"macrocells.offset", "not the first page after"});
    make();
    // ... and the same edit without resealing is also caught by the checksum or the layout.
    editHeader(path, [](nlohmann::json& j) { j["data_offset"] = 4096; }, false);
    expectRefused("data_offset 4096 unsealed", {"macrocells.offset"});
    make();
    editHeader(path, [](nlohmann::json& j) { j["data_offset"] = 0; }, true);
    expectRefused("data_offset 0", {"data_offset"});
    make();
    editHeader(path, [](nlohmann::json& j) { j["macrocells"]["levels"][0][0] = 9; }, true);
    expectRefused("levels", {"macrocells.levels", "does not match"});
    make();
    editHeader(path, [](nlohmann::json& j) {
        j["macrocells"]["bytes"] = 8;
        j["file_bytes"] = j["macrocells"]["offset"].get<uint64_t>() + 8;
    }, true);
    expectRefused("macrocell bytes", {"macrocells.bytes", "macrocells need"});
    // A field that is valid on its own, edited: only the checksum can tell.
    make();
    editHeader(path, [](nlohmann::json& j) { j["spacing"] = {2.0, 1.0, 1.0}; }, false);
    expectRefused("spacing edited", {"header checksum mismatch", "damaged or edited"});
    make();
    editHeader(path, [](nlohmann::json& j) { j["value_range"] = {0.0, 1000.0}; }, false);
    expectRefused("value range edited", {"header checksum mismatch"});
    // The same edits resealed are accepted (the checksum is what refused them), and so is a
    // header written before checksums existed.
    make();
    editHeader(path, [](nlohmann::json& j) { j["spacing"] = {2.0, 1.0, 1.0}; }, true);
    auto v = BrickedVolume::open(path);
    ASSERT_TRUE(v.ok()) << v.message();
    EXPECT_EQ(v->header().spacing[0], 2.0);
    make();
    editHeader(path, [](nlohmann::json& j) { j.erase(VolumeHeader::kChecksumKey); }, false);
    v = BrickedVolume::open(path);
    ASSERT_TRUE(v.ok()) << v.message();
    EXPECT_FALSE(v->header().hasChecksum);
}

// A number outside its field's type, resealed so only the field's own check can refuse it: the
// reader converted 6.5e30 to uint64_t (undefined behaviour, found by the volume_header fuzz
// harness), wrapped 2^40 into an int and took -1 as 2^64 - 1. Each is refused naming the field.
TEST(Dataset, AHeaderNumberOutsideItsFieldsTypeIsRefused) {
    const auto dir = tempDir();
    const std::string path = (dir / "n.vmdsm").string();
    auto refused = [&](const char* what, const std::function<void(nlohmann::json&)>& edit,
                       std::initializer_list<const char*> words) {
        ASSERT_TRUE(writeDataset<uint8_t>(path, {20, 20, 20}, [](auto x, auto, auto) {
                        return uint8_t(x);
                    }).ok());
        editHeader(path, edit, true);
        auto v = BrickedVolume::open(path);
        ASSERT_FALSE(v.ok()) << what << ": accepted";
        for (const char* w : words)
            EXPECT_NE(v.message().find(w), std::string::npos) << what << ": " << v.message();
    };
    refused("dims 6.5e30", [](nlohmann::json& j) { j["dims"][0] = 6.554e30; },
            {"'dims'", "dims[0]", "outside"});
    refused("version 2^40", [](nlohmann::json& j) { j["version"] = int64_t(1) << 40; },
            {"'version'", "outside"});
    refused("data_offset -1", [](nlohmann::json& j) { j["data_offset"] = -1; },
            {"'data_offset'", "outside"});
    refused("level 2.5", [](nlohmann::json& j) { j["macrocells"]["levels"][0][1] = 2.5; },
            {"'levels'", "an integer"});
    refused("dims of 4", [](nlohmann::json& j) { j["dims"].push_back(1); },
            {"'dims'", "an array of 3"});
}

// The index-to-world transform and the value scale: absent (files from before them) means the
// spacing-only transform; present, they are read back as written and checked.
TEST(Dataset, IndexToWorldAndValueScaleInTheHeader) {
    const auto dir = tempDir();
    const std::string path = (dir / "w.vmdsm").string();
    auto make = [&] {
        ASSERT_TRUE(writeDataset<uint8_t>(path, {20, 20, 20}, [](auto x, auto, auto) {
                        return uint8_t(x);
                    }).ok());
    };
    make();
    auto v = BrickedVolume::open(path);
    ASSERT_TRUE(v.ok()) << v.message();
    EXPECT_FALSE(v->header().indexToWorld.has_value());
    EXPECT_FALSE(v->header().valueScale.has_value());
    EXPECT_FALSE(v->header().toJson().contains("index_to_world"));  // old files stay as they were
    EXPECT_EQ(v->header().worldTransform(), WorldTransform::fromSpacing({1, 1, 1}));

    // A flipped, rotated transform with spacing (2, 1, 3).
    const nlohmann::json m = {{{0, 1, 0, 5}, {-2, 0, 0, 6}, {0, 0, -3, 7}, {0, 0, 0, 1}}};
    editHeader(path, [&](nlohmann::json& j) {
        j["spacing"] = {2.0, 1.0, 3.0};
        j["index_to_world"] = {{"matrix", m[0]}, {"space", "LPS"}};
        j["value_scale"] = {{"slope", 2.0}, {"intercept", -1024.0}, {"from", "test"}};
    }, true);
    v = BrickedVolume::open(path);
    ASSERT_TRUE(v.ok()) << v.message();
    ASSERT_TRUE(v->header().indexToWorld.has_value());
    const WorldTransform& t = *v->header().indexToWorld;
    EXPECT_EQ(t.apply(1, 1, 1), (std::array<double, 3>{6, 4, 4}));
    EXPECT_LT(t.determinant(), 0);
    EXPECT_EQ(v->header().valueScale->intercept, -1024);
    EXPECT_EQ(v->header().toJson()["index_to_world"]["matrix"], m[0]);

    auto refused = [&](const char* what, const std::function<void(nlohmann::json&)>& edit,
                       std::initializer_list<const char*> words) {
        make();
        editHeader(path, edit, true);
        auto r = BrickedVolume::open(path);
        ASSERT_FALSE(r.ok()) << what << ": accepted";
        for (const char* w : words)
            EXPECT_NE(r.message().find(w), std::string::npos) << what << ": " << r.message();
    };
    auto withMatrix = [](nlohmann::json mm) {
        return [mm](nlohmann::json& j) {
            j["index_to_world"] = {{"matrix", mm}, {"space", "LPS"}};
        };
    };
    refused("singular", withMatrix({{1, 0, 0, 0}, {1, 0, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}}),
            {"index_to_world", "zero vector"});
    refused("parallel", withMatrix({{1, 1, 0, 0}, {0, 0, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}}),
            {"index_to_world", "singular"});
    refused("not affine", withMatrix({{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 1, 1}}),
            {"index_to_world", "0 0 0 1"});
    refused("spacing", withMatrix({{3, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}}),
            {"index_to_world", "length 3", "'spacing'[0] is 1"});
    refused("shape", [](nlohmann::json& j) { j["index_to_world"] = {{"matrix", 3}}; },
            {"index_to_world", "matrix"});
    refused("scale", [](nlohmann::json& j) {
        j["value_scale"] = {{"slope", 0.0}, {"intercept", 0.0}, {"from", "x"}};
    }, {"value_scale", "slope"});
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
