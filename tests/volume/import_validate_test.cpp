// validateSource (volume/importers/import_source.h), reached by every importer: a small file
// whose header claims a huge volume (each axis within BrickLayout's 2^24, the product within its
// 2^46 voxels) is refused as truncated at once. It used to build a whole BrickLayout to check
// the limits, whose per-axis tables then had millions of entries: a 1 KB MRC header cost
// seconds and hundreds of MiB before it was refused (the import_mrc fuzz harness's timeout,
// tests/fuzz/corpus/import_mrc/timeout-huge-dims).
#include <gtest/gtest.h>

#include <chrono>
#include <string>
#include <vector>

#include "import_test_util.h"
#include "volume/brick_layout.h"

namespace vmdsm::volume {
namespace {

using namespace testutil;

// Every header here claims 16·10^6 x 4·10^6 x 1 voxels (each axis and the product within the
// limits), over a few bytes of data.
Synthetic huge(SampleType t) {
    Synthetic s;
    s.dims = {16000000, 4000000, 1};
    s.type = t;
    return s;
}

TEST(ValidateSource, AHugeVolumeOverATinyFileIsRefusedAtOnceByEveryImporter) {
    TempDir dir;
    const Synthetic s = huge(SampleType::kUint8);
    const Synthetic s16 = huge(SampleType::kInt16);
    struct Case {
        std::string file;
        std::string bytes;
        InputFormat format;
    };
    const std::vector<Case> cases = {
        {"huge.mrc", mrcHeader(s16, MrcOptions{}) + "abcd", InputFormat::kMrc},
        {"huge.nrrd", nrrdHeader(s, "raw", ByteOrder::kLittle) + "\nabcd", InputFormat::kNrrd},
        {"huge.mha", mhdHeader(s, ByteOrder::kLittle, false, "LOCAL") + "abcd",
         InputFormat::kMetaImage},
        {"huge.vtk", vtkHeader(s, true) + "abcd", InputFormat::kVtk},
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(c.file);
        writeFile(dir.file(c.file), c.bytes);
        const auto t0 = std::chrono::steady_clock::now();
        auto src = importVolume(dir.file(c.file), c.format, std::nullopt, ImportOptions{});
        const auto took = std::chrono::steady_clock::now() - t0;
        ASSERT_FALSE(src.ok());
        EXPECT_NE(src.message().find("truncated"), std::string::npos) << src.message();
        EXPECT_NE(src.message().find(c.file), std::string::npos) << src.message();
        // Arithmetic only: microseconds. With the tables it took about a second here (Release)
        // and over 10 s under ASan.
        EXPECT_LT(took, std::chrono::milliseconds(200)) << src.message();
    }
}

// The limits themselves are still BrickLayout's, named with the file.
TEST(ValidateSource, DimsBeyondBrickLayoutsLimitsAreRefusedNamingTheFile) {
    TempDir dir;
    Synthetic s = huge(SampleType::kUint8);
    s.dims = {kMaxDim + 1, 1, 1};
    writeFile(dir.file("axis.nrrd"), nrrdHeader(s, "raw", ByteOrder::kLittle) + "\nabcd");
    expectFailure(dir.file("axis.nrrd"), InputFormat::kNrrd,
                  {"axis.nrrd", "dimension x = 16777217 exceeds the limit 16777216"});
    s.dims = {kMaxDim, kMaxDim, 2};
    writeFile(dir.file("volume.nrrd"), nrrdHeader(s, "raw", ByteOrder::kLittle) + "\nabcd");
    expectFailure(dir.file("volume.nrrd"), InputFormat::kNrrd,
                  {"volume.nrrd", "exceeds the limit of 70368744177664 voxels"});
}

}  // namespace
}  // namespace vmdsm::volume

namespace vmdsm::volume {
namespace {

// An HDF5 file whose root group (an old-style symbol table) has a corrupt local heap: libhdf5
// 1.10 crashed (SEGV) reading it inside H5Ovisit, and in H5Lexists too, found by the import_hdf5
// fuzz harness. The importer checks each group before it reads its links and refuses the file.
TEST(ValidateSource, AnHdf5FileWithACorruptGroupIsRefusedNotACrash) {
    TempDir dir;
    const std::string bytes = readFile(std::string(VMDSM_SOURCE_DIR) +
                                       "/tests/fuzz/corpus/import_hdf5/crash-corrupt-group-heap");
    ASSERT_GT(bytes.size(), 1000u);
    writeFile(dir.file("corrupt.h5"), bytes);
    for (const std::string& name : {dir.file("corrupt.h5"), dir.file("corrupt.h5") + ":/volume"}) {
        auto src = importVolume(name, InputFormat::kHdf5, std::nullopt, ImportOptions{});
        ASSERT_FALSE(src.ok()) << name;
        EXPECT_NE(src.message().find("corrupt HDF5 file"), std::string::npos) << src.message();
    }
}

// A 123-byte HDF5 file whose version 0 superblock points at a driver information block claiming
// 1.7 GB: libhdf5 1.10 allocated and zero-filled that much (5 s, 1.7 GB, an out-of-memory under
// the import_hdf5 fuzz harness) before it found the file too short. The importer checks the
// block against the file first and refuses it at once.
TEST(ValidateSource, AnHdf5DriverInfoBlockPastTheEndOfTheFileIsRefusedAtOnce) {
    TempDir dir;
    const std::string bytes = readFile(std::string(VMDSM_SOURCE_DIR) +
                                       "/tests/fuzz/corpus/import_hdf5/oom-driver-info-block");
    ASSERT_EQ(bytes.size(), 123u);
    writeFile(dir.file("drv.h5"), bytes);
    auto src = importVolume(dir.file("drv.h5"), InputFormat::kHdf5, std::nullopt, ImportOptions{});
    ASSERT_FALSE(src.ok());
    EXPECT_NE(src.message().find("driver information block claims 1728053248 bytes"),
              std::string::npos)
        << src.message();
    // The block's address beyond the file altogether.
    std::string far = bytes;
    far[48] = char(0x7f);
    writeFile(dir.file("far.h5"), far);
    src = importVolume(dir.file("far.h5"), InputFormat::kHdf5, std::nullopt, ImportOptions{});
    ASSERT_FALSE(src.ok());
    EXPECT_NE(src.message().find("block (at 127) is past the end"), std::string::npos)
        << src.message();
}

}  // namespace
}  // namespace vmdsm::volume
