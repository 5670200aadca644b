// NIfTI-1 importer: the bonsai .nii.gz against its README, synthetic .nii / .nii.gz / .hdr+.img in
// both header byte orders and every supported datatype, and broken headers.
#include <gtest/gtest.h>

#include "import_test_util.h"

namespace vmdsm::volume {
namespace {

using namespace testutil;

TEST(ImportNifti, BonsaiMatchesReadme) {
    const std::string path = datasetPath("bonsai_ct_uint8/bonsai.nii.gz");
    VMDSM_REQUIRE_DATASET(path);
    TempDir dir;
    auto src = importNifti(path);
    ASSERT_TRUE(src.ok()) << src.message();
    EXPECT_EQ(src->dims, (Dims3{256, 256, 256}));
    EXPECT_EQ(src->sampleType, SampleType::kUint8);
    EXPECT_EQ(src->compression, Compression::kGzip);
    EXPECT_EQ(src->streamSkip, 352u);
    EXPECT_TRUE(src->warnings.empty());  // scl_slope 1, scl_inter 0
    auto r = brickVolume(*src, dir.file("bonsai.vmdsm"), quietOptions());
    ASSERT_TRUE(r.ok()) << r.message();
    auto vol = BrickedVolume::open(dir.file("bonsai.vmdsm"));
    ASSERT_TRUE(vol.ok()) << vol.message();
    const VolumeStats st = statsOf(*vol);
    // README: payload sha256, min 0, max 255, mean 13.4648, non-zero 20.18 %, spacing 1 1 1.
    EXPECT_EQ(st.sha256, "d5c346c6c7507e88ba2bb93700d1223188f0566a93956ede73ea2df9559c2e4e");
    EXPECT_EQ(st.min, 0);
    EXPECT_EQ(st.max, 255);
    EXPECT_NEAR(st.mean, 13.4648, 5e-5);
    EXPECT_NEAR(st.nonZeroFraction, 0.2018, 5e-5);
    EXPECT_EQ(vol->header().spacing, (std::array<double, 3>{1, 1, 1}));
    EXPECT_EQ(vol->header().provenance["format"], "nifti");
}

TEST(ImportNifti, EveryDatatypeBothHeaderOrdersAndContainers) {
    TempDir dir;
    for (SampleType t : {SampleType::kUint8, SampleType::kInt8, SampleType::kUint16,
                         SampleType::kInt16, SampleType::kUint32, SampleType::kInt32,
                         SampleType::kFloat32, SampleType::kFloat64})
        for (ByteOrder o : {ByteOrder::kLittle, ByteOrder::kBig}) {
            SCOPED_TRACE(std::string(sampleTypeName(t)) + " " + std::string(byteOrderName(o)));
            const Synthetic s = makeSynthetic({19, 8, 35}, t, uint32_t(t) + 40);
            NiftiOptions no;
            no.order = o;
            no.voxOffset = 368;  // past an (empty) extension area
            const std::string nii = niftiHeader(s, no) + sampleBytes(s, o);
            writeFile(dir.file("v.nii"), nii);
            importAndCheck(dir.file("v.nii"), InputFormat::kAuto, s);
            writeFile(dir.file("v.nii.gz"), gzipBytes(nii));
            importAndCheck(dir.file("v.nii.gz"), InputFormat::kAuto, s);
            no.pair = true;
            writeFile(dir.file("p.hdr"), niftiHeader(s, no));
            writeFile(dir.file("p.img"), sampleBytes(s, o));
            importAndCheck(dir.file("p.hdr"), InputFormat::kAuto, s);
            auto src = importNifti(dir.file("v.nii"));
            ASSERT_TRUE(src.ok());
            EXPECT_FLOAT_EQ(float(src->spacing[0]), 0.8f);
            EXPECT_FLOAT_EQ(float(src->spacing[2]), 2.5f);
            EXPECT_EQ(src->voxelType(), storedType(t));
        }
}

TEST(ImportNifti, SlopeIsStatedNotApplied) {
    TempDir dir;
    const Synthetic s = makeSynthetic({4, 5, 6}, SampleType::kInt16);
    NiftiOptions no;
    no.slope = 2;
    no.inter = -1024;
    writeFile(dir.file("s.nii"), niftiHeader(s, no) + sampleBytes(s, ByteOrder::kLittle));
    auto src = importNifti(dir.file("s.nii"));
    ASSERT_TRUE(src.ok()) << src.message();
    ASSERT_EQ(src->warnings.size(), 1u);
    EXPECT_NE(src->warnings[0].find("scl_slope = 2"), std::string::npos) << src->warnings[0];
    EXPECT_NE(src->warnings[0].find("not applied"), std::string::npos);
    importAndCheck(dir.file("s.nii"), InputFormat::kNifti, s);  // raw values stored
    auto r = brickVolume(*src, dir.file("s.vmdsm"), quietOptions());
    ASSERT_TRUE(r.ok());
    EXPECT_NE(r->header.provenance["input"]["notes"].dump().find("scl_slope"), std::string::npos);
}

TEST(ImportNifti, BrokenFiles) {
    TempDir dir;
    const Synthetic s = makeSynthetic({8, 8, 8}, SampleType::kInt16);
    const std::string bytes = sampleBytes(s, ByteOrder::kLittle);
    NiftiOptions no;
    const std::string nii = niftiHeader(s, no) + bytes;

    std::string magic = nii;
    std::memcpy(magic.data() + 344, "xyz\0", 4);
    writeFile(dir.file("magic.nii"), magic);
    expectFailure(dir.file("magic.nii"), InputFormat::kNifti, {"magic.nii", "bad magic"});
    no.sizeofHdr = 540;
    writeFile(dir.file("two.nii"), niftiHeader(s, no) + bytes);
    expectFailure(dir.file("two.nii"), InputFormat::kNifti, {"two.nii", "NIfTI-2"});
    no = NiftiOptions{};
    no.sizeofHdr = 1234;
    writeFile(dir.file("size.nii"), niftiHeader(s, no) + bytes);
    expectFailure(dir.file("size.nii"), InputFormat::kNifti, {"size.nii", "sizeof_hdr = 1234"});
    no = NiftiOptions{};
    for (int dt : {32, 128, 1024, 1792, 77}) {
        no.datatype = dt;
        no.bitpix = 16;
        writeFile(dir.file("dt.nii"), niftiHeader(s, no) + bytes);
        expectFailure(dir.file("dt.nii"), InputFormat::kNifti,
                      {"dt.nii", "datatype " + std::to_string(dt), "not supported"});
    }
    no = NiftiOptions{};
    no.bitpix = 8;
    writeFile(dir.file("bitpix.nii"), niftiHeader(s, no) + bytes);
    expectFailure(dir.file("bitpix.nii"), InputFormat::kNifti, {"bitpix.nii", "bitpix = 8"});
    no = NiftiOptions{};
    no.dim4 = 5;
    writeFile(dir.file("4d.nii"), niftiHeader(s, no) + bytes);
    // 4-D is a time series (vmdsm brick makes one); its data must hold every volume.
    expectFailure(dir.file("4d.nii"), InputFormat::kNifti, {"4d.nii", "truncated", "x 5 volumes"});
    no = NiftiOptions{};
    no.voxOffset = 348;
    writeFile(dir.file("off.nii"), niftiHeader(s, no) + bytes);
    expectFailure(dir.file("off.nii"), InputFormat::kNifti, {"off.nii", "vox_offset"});
    // A vox_offset beyond any offset (found by fuzzing: converting it overflowed).
    std::string huge = nii;
    const float farOffset = 6.5e21f;
    std::memcpy(huge.data() + 108, &farOffset, 4);
    writeFile(dir.file("huge.nii"), huge);
    expectFailure(dir.file("huge.nii"), InputFormat::kNifti, {"huge.nii", "vox_offset", "invalid"});
    writeFile(dir.file("trunc.nii"), nii.substr(0, nii.size() - 10));
    expectFailure(dir.file("trunc.nii"), InputFormat::kNifti, {"trunc.nii", "truncated"});
    writeFile(dir.file("short.nii"), nii.substr(0, 200));
    expectFailure(dir.file("short.nii"), InputFormat::kNifti, {"short.nii", "348 bytes"});
    writeFile(dir.file("trunc.nii.gz"), gzipBytes(nii.substr(0, nii.size() - 10)));
    expectFailure(dir.file("trunc.nii.gz"), InputFormat::kNifti, {"trunc.nii.gz", "truncated"});
    const std::string gz = gzipBytes(nii);
    writeFile(dir.file("cut.nii.gz"), gz.substr(0, gz.size() - 100));
    expectFailure(dir.file("cut.nii.gz"), InputFormat::kNifti, {"cut.nii.gz", "truncated"});
    writeFile(dir.file("long.nii"), nii + "x");
    expectFailure(dir.file("long.nii"), InputFormat::kNifti, {"long.nii", "size mismatch"});
    no = NiftiOptions{};
    no.pair = true;
    writeFile(dir.file("lonely.hdr"), niftiHeader(s, no));
    expectFailure(dir.file("lonely.hdr"), InputFormat::kNifti, {"lonely.img", "does not exist"});
    // NaN in float32.
    Synthetic f = makeSynthetic({8, 8, 8}, SampleType::kFloat32);
    f.v[7 + 8 * (7 + 8 * 7)] = NAN;
    writeFile(dir.file("nan.nii.gz"),
              gzipBytes(niftiHeader(f, NiftiOptions{}) + sampleBytes(f, ByteOrder::kLittle)));
    expectFailure(dir.file("nan.nii.gz"), InputFormat::kNifti, {"nan.nii.gz", "voxel (7, 7, 7)", "NaN"});
}

}  // namespace
}  // namespace vmdsm::volume
