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

// scl_slope/scl_inter are applied: integral scales keep an integer type when the range allows
// (int16 · 2 − 1024 needs int32, stored as float32), others give float32.
TEST(ImportNifti, SlopeAndInterceptAreApplied) {
    TempDir dir;
    const Synthetic s = makeSynthetic({4, 5, 6}, SampleType::kInt16);
    NiftiOptions no;
    no.slope = 2;
    no.inter = -1024;
    writeFile(dir.file("s.nii"), niftiHeader(s, no) + sampleBytes(s, ByteOrder::kLittle));
    auto src = importNifti(dir.file("s.nii"));
    ASSERT_TRUE(src.ok()) << src.message();
    ASSERT_TRUE(src->valueScale.has_value());
    EXPECT_EQ(src->valueScale->slope, 2);
    EXPECT_EQ(src->valueScale->intercept, -1024);
    Synthetic want = s;
    want.type = SampleType::kInt32;
    for (double& v : want.v) v = 2 * v - 1024;
    importAndCheck(dir.file("s.nii"), InputFormat::kNifti, want);
    auto r = brickVolume(*src, dir.file("s.vmdsm"), quietOptions());
    ASSERT_TRUE(r.ok()) << r.message();
    ASSERT_TRUE(r->header.valueScale.has_value());
    EXPECT_EQ(r->header.valueScale->from, "NIfTI scl_slope/scl_inter");
    auto vol = BrickedVolume::open(dir.file("s.vmdsm"));
    ASSERT_TRUE(vol.ok()) << vol.message();
    EXPECT_EQ(vol->header().valueScale, r->header.valueScale);  // read back from the header
    EXPECT_NE(r->header.provenance["input"]["notes"].dump().find("scl_slope/scl_inter applied"),
              std::string::npos);

    // uint8 + 1000: uint16; a gzipped big-endian uint16 · 0.5 + 0.25: float32.
    const Synthetic u = makeSynthetic({7, 3, 5}, SampleType::kUint8, 9);
    no = NiftiOptions{};
    no.inter = 1000;
    writeFile(dir.file("u.nii"), niftiHeader(u, no) + sampleBytes(u, ByteOrder::kLittle));
    Synthetic uw = u;
    uw.type = SampleType::kUint16;
    for (double& v : uw.v) v += 1000;
    importAndCheck(dir.file("u.nii"), InputFormat::kNifti, uw);
    const Synthetic h = makeSynthetic({9, 4, 3}, SampleType::kUint16, 5);
    no = NiftiOptions{};
    no.order = ByteOrder::kBig;
    no.slope = 0.5f;
    no.inter = 0.25f;
    writeFile(dir.file("h.nii.gz"),
              gzipBytes(niftiHeader(h, no) + sampleBytes(h, ByteOrder::kBig)));
    Synthetic hw = h;
    hw.type = SampleType::kFloat64;
    for (double& v : hw.v) v = v * 0.5 + 0.25;
    importAndCheck(dir.file("h.nii.gz"), InputFormat::kNifti, hw);
    // Slope 0 (and 1/0) mean no scaling.
    no = NiftiOptions{};
    no.slope = 0;
    no.inter = 5;
    writeFile(dir.file("z.nii"), niftiHeader(s, no) + sampleBytes(s, ByteOrder::kLittle));
    auto zs = importNifti(dir.file("z.nii"));
    ASSERT_TRUE(zs.ok()) << zs.message();
    EXPECT_FALSE(zs->valueScale.has_value());
    importAndCheck(dir.file("z.nii"), InputFormat::kNifti, s);
}

// Hand-computed transforms (nifti1.h methods 2 and 3), converted from RAS to LPS by negating
// the x and y rows.
TEST(ImportNifti, OrientationFromSformAndQform) {
    TempDir dir;
    const Synthetic s = makeSynthetic({6, 5, 4}, SampleType::kUint8);
    const std::string bytes = sampleBytes(s, ByteOrder::kLittle);
    auto load = [&](const NiftiOptions& no, const std::string& name) {
        writeFile(dir.file(name), niftiHeader(s, no) + bytes);
        auto src = importNifti(dir.file(name));
        EXPECT_TRUE(src.ok()) << src.message();
        return src;
    };

    // No codes: no orientation, spacing from pixdim as before.
    auto none = load(NiftiOptions{}, "none.nii");
    ASSERT_TRUE(none.ok());
    EXPECT_FALSE(none->indexToWorld.has_value());

    // An oblique sform with a shear-free rotation of 30° about z and an offset.
    NiftiOptions no;
    no.sformCode = 2;
    const double c30 = std::cos(M_PI / 6), s30 = std::sin(M_PI / 6);
    no.srow = {float(0.8 * c30), float(-0.9 * s30), 0, 10,
               float(0.8 * s30), float(0.9 * c30),  0, -20,
               0,                0,                 2.5, 30};
    auto sf = load(no, "sform.nii");
    ASSERT_TRUE(sf.ok());
    ASSERT_TRUE(sf->indexToWorld.has_value());
    EXPECT_EQ(sf->indexToWorld->space, "LPS");
    expectTransform(*sf->indexToWorld, {{{-0.69282032, 0.45, 0, -10},
                                         {-0.4, -0.77942286, 0, 20},
                                         {0, 0, 2.5, 30}}});
    EXPECT_NEAR(sf->spacing[0], 0.8, 1e-6);
    EXPECT_NEAR(sf->spacing[1], 0.9, 1e-6);
    EXPECT_NEAR(sf->spacing[2], 2.5, 1e-6);
    EXPECT_GT(sf->indexToWorld->determinant(), 0);

    // An oblique qform: (b, c, d) = (0.1, 0.2, 0.3), a = sqrt(0.86); R from nifti1.h's formula,
    // columns scaled by pixdim, offset qoffset; then x, y negated.
    no = NiftiOptions{};
    no.qformCode = 1;
    no.quatern = {0.1f, 0.2f, 0.3f};
    no.qoffset = {10, -20, 30};
    auto qf = load(no, "qform.nii");
    ASSERT_TRUE(qf.ok());
    ASSERT_TRUE(qf->indexToWorld.has_value());
    expectTransform(*qf->indexToWorld, {{{-0.592, 0.46477540, -1.07736185, -10},
                                         {-0.47713369, -0.72, 0.16368092, 20},
                                         {-0.24875579, 0.27492513, 2.25, 30}}});

    // qfac = −1 and a 90° rotation about z: a left-handed (flipped) transform.
    no = NiftiOptions{};
    no.qformCode = 1;
    no.qfac = -1;
    no.quatern = {0, 0, float(std::sqrt(0.5))};
    no.qoffset = {1, 2, 3};
    auto fl = load(no, "flip.nii");
    ASSERT_TRUE(fl.ok());
    ASSERT_TRUE(fl->indexToWorld.has_value());
    // RAS: i → (0, 0.8, 0), j → (−0.9, 0, 0), k → (0, 0, −2.5).
    expectTransform(*fl->indexToWorld, {{{0, 0.9, 0, -1}, {-0.8, 0, 0, -2}, {0, 0, -2.5, 3}}});
    EXPECT_LT(fl->indexToWorld->determinant(), 0);

    // Both codes: the sform wins (as in ITK and nibabel).
    no.sformCode = 1;
    no.srow = {2, 0, 0, 0, 0, 3, 0, 0, 0, 0, 4, 0};
    auto both = load(no, "both.nii");
    ASSERT_TRUE(both.ok());
    expectTransform(*both->indexToWorld, {{{-2, 0, 0, 0}, {0, -3, 0, 0}, {0, 0, 4, 0}}});
    EXPECT_EQ(both->spacing, (std::array<double, 3>{2, 3, 4}));

    // Into the header and back.
    auto r = brickVolume(*qf, dir.file("q.vmdsm"), quietOptions());
    ASSERT_TRUE(r.ok()) << r.message();
    auto vol = BrickedVolume::open(dir.file("q.vmdsm"));
    ASSERT_TRUE(vol.ok()) << vol.message();
    ASSERT_TRUE(vol->header().indexToWorld.has_value());
    EXPECT_EQ(*vol->header().indexToWorld, *qf->indexToWorld);
    EXPECT_EQ(vol->header().spacing, qf->spacing);
    // --spacing keeps the directions and the origin.
    BrickerOptions o = quietOptions();
    o.spacing = std::array<double, 3>{1, 2, 3};
    auto r2 = brickVolume(*fl, dir.file("f.vmdsm"), o);
    ASSERT_TRUE(r2.ok()) << r2.message();
    expectTransform(*r2->header.indexToWorld, {{{0, 2, 0, -1}, {-1, 0, 0, -2}, {0, 0, -3, 3}}});
}

TEST(ImportNifti, BadOrientationAndScaling) {
    TempDir dir;
    const Synthetic s = makeSynthetic({4, 4, 4}, SampleType::kUint8);
    const std::string bytes = sampleBytes(s, ByteOrder::kLittle);
    auto bad = [&](const NiftiOptions& no, const std::string& name,
                   const std::vector<std::string>& needles) {
        writeFile(dir.file(name), niftiHeader(s, no) + bytes);
        std::vector<std::string> n = needles;
        n.push_back(name);
        expectFailure(dir.file(name), InputFormat::kNifti, n);
    };
    NiftiOptions no;
    no.qformCode = 1;
    no.quatern = {0.9f, 0.9f, 0};
    bad(no, "quat.nii", {"qform", "quaternion out of range"});
    no.quatern = {NAN, 0, 0};
    bad(no, "qnan.nii", {"qform", "not finite"});
    no.quatern = {0, 0, 0};
    no.pixdim = {1, 0, 1};
    bad(no, "zero.nii", {"qform", "pixdim[2] = 0", "positive"});
    no.pixdim = {1, 1, -2};
    bad(no, "neg.nii", {"qform", "pixdim[3] = -2"});
    no = NiftiOptions{};
    no.sformCode = 1;
    no.srow = {1, 2, 0, 0, 2, 4, 0, 0, 0, 0, 1, 0};  // i and j parallel
    bad(no, "sing.nii", {"sform", "singular"});
    no.srow = {1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0};  // j is the zero vector
    bad(no, "zcol.nii", {"sform", "zero vector"});
    no.srow = {1, 0, 0, INFINITY, 0, 1, 0, 0, 0, 0, 1, 0};
    bad(no, "inf.nii", {"sform", "not finite"});
    no = NiftiOptions{};
    no.slope = 2;
    no.inter = NAN;
    bad(no, "inter.nii", {"scl_inter", "not finite"});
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
