// Raw importer: the real raw.gz datasets against their READMEs, synthetic files of every sample
// type in both byte orders, and broken copies.
#include <gtest/gtest.h>

#include "import_test_util.h"

namespace vmdsm::volume {
namespace {

using namespace testutil;

const SampleType kAllTypes[] = {SampleType::kUint8,  SampleType::kInt8,   SampleType::kUint16,
                                SampleType::kInt16,  SampleType::kUint32, SampleType::kInt32,
                                SampleType::kFloat32, SampleType::kFloat64};

RawParams raw(Dims3 d, SampleType t, ByteOrder o = ByteOrder::kLittle, uint64_t skip = 0) {
    RawParams p;
    p.dims = d;
    p.type = t;
    p.byteOrder = o;
    p.skip = skip;
    return p;
}

TEST(ImportRaw, LidcChestCtMatchesReadme) {
    const std::string path = datasetPath("lidc_chest_ct_uint8/lidc2_256x256x133_uint8.raw.gz");
    VMDSM_REQUIRE_DATASET(path);
    TempDir dir;
    auto src = importRaw(path, raw({256, 256, 133}, SampleType::kUint8));
    ASSERT_TRUE(src.ok()) << src.message();
    EXPECT_EQ(src->compression, Compression::kGzip);
    auto r = brickVolume(*src, dir.file("lidc.vmdsm"), quietOptions());
    ASSERT_TRUE(r.ok()) << r.message();
    auto vol = BrickedVolume::open(dir.file("lidc.vmdsm"));
    ASSERT_TRUE(vol.ok()) << vol.message();
    const VolumeStats st = statsOf(*vol);
    // README: sha256 after gunzip, min 0, max 255, mean 7.0545, non-zero 16.39 %.
    EXPECT_EQ(st.sha256, "d697a46dadafc1b2e08b9c088e7e78b905c3ddfa602f397992f54cd593ec8b25");
    EXPECT_EQ(st.min, 0);
    EXPECT_EQ(st.max, 255);
    EXPECT_NEAR(st.mean, 7.0545, 5e-5);
    EXPECT_NEAR(st.nonZeroFraction, 0.1639, 5e-5);
    EXPECT_EQ(vol->header().valueMin, 0);
    EXPECT_EQ(vol->header().valueMax, 255);
}

TEST(ImportRaw, HeadSqInt16MatchesReadme) {
    const std::string path = datasetPath("headsq_ct_int16/headsq_64x64x93_int16_le.raw.gz");
    VMDSM_REQUIRE_DATASET(path);
    TempDir dir;
    auto src = importRaw(path, raw({64, 64, 93}, SampleType::kInt16));
    ASSERT_TRUE(src.ok()) << src.message();
    auto r = brickVolume(*src, dir.file("headsq.vmdsm"), quietOptions());
    ASSERT_TRUE(r.ok()) << r.message();
    auto vol = BrickedVolume::open(dir.file("headsq.vmdsm"));
    ASSERT_TRUE(vol.ok()) << vol.message();
    const VolumeStats st = statsOf(*vol);
    // README: sha256 after gunzip, min 0, max 3926, mean 507.687, non-zero 84.6 %.
    EXPECT_EQ(st.sha256, "35b0a0101e612dc83ff56295b09e1ac95c8462198def11a8db1297f8aed3e5f6");
    EXPECT_EQ(st.min, 0);
    EXPECT_EQ(st.max, 3926);
    EXPECT_NEAR(st.mean, 507.687, 5e-4);
    EXPECT_NEAR(st.nonZeroFraction, 0.846, 5e-4);
}

TEST(ImportRaw, EverySampleTypeBothByteOrders) {
    TempDir dir;
    for (SampleType t : kAllTypes)
        for (ByteOrder o : {ByteOrder::kLittle, ByteOrder::kBig}) {
            SCOPED_TRACE(std::string(sampleTypeName(t)) + " " + std::string(byteOrderName(o)));
            const Synthetic s = makeSynthetic({17, 33, 65}, t, uint32_t(t) * 2 + uint32_t(o));
            const std::string path = dir.file("v.raw");
            writeFile(path, sampleBytes(s, o));
            importAndCheck(path, InputFormat::kRaw, s, raw(s.dims, t, o));
        }
}

TEST(ImportRaw, AwkwardSizesSkipAndGzip) {
    TempDir dir;
    for (Dims3 d : {Dims3{1, 1, 1}, Dims3{2, 2, 2}, Dims3{31, 32, 33}, Dims3{1, 40, 3},
                    Dims3{65, 3, 1}, Dims3{5, 1, 70}}) {
        SCOPED_TRACE(std::to_string(d[0]) + "x" + std::to_string(d[1]) + "x" + std::to_string(d[2]));
        const Synthetic s = makeSynthetic(d, SampleType::kInt16, uint32_t(d[0] + d[2]));
        const std::string bytes = sampleBytes(s, ByteOrder::kBig);
        writeFile(dir.file("v.raw"), "HEADER-17-BYTES!!" + bytes);
        importAndCheck(dir.file("v.raw"), InputFormat::kRaw, s,
                       raw(d, SampleType::kInt16, ByteOrder::kBig, 17));
        writeFile(dir.file("v.raw.gz"), gzipBytes("0123" + bytes));
        importAndCheck(dir.file("v.raw.gz"), InputFormat::kRaw, s,
                       raw(d, SampleType::kInt16, ByteOrder::kBig, 4));
    }
}

TEST(ImportRaw, ConcatenatedGzipMembers) {
    TempDir dir;
    const Synthetic s = makeSynthetic({20, 20, 20}, SampleType::kUint8);
    const std::string bytes = sampleBytes(s, ByteOrder::kLittle);
    writeFile(dir.file("v.raw.gz"),
              gzipBytes(bytes.substr(0, 1234)) + gzipBytes(bytes.substr(1234)));
    importAndCheck(dir.file("v.raw.gz"), InputFormat::kRaw, s, raw(s.dims, SampleType::kUint8));
}

TEST(ImportRaw, BrokenFiles) {
    TempDir dir;
    const Synthetic s = makeSynthetic({17, 9, 40}, SampleType::kUint16);
    const std::string bytes = sampleBytes(s, ByteOrder::kLittle);
    const RawParams p = raw(s.dims, SampleType::kUint16);

    writeFile(dir.file("trunc.raw"), bytes.substr(0, bytes.size() - 1));
    expectFailure(dir.file("trunc.raw"), InputFormat::kRaw, {"trunc.raw", "truncated", "12240"}, p);

    writeFile(dir.file("big.raw"), bytes + "xx");
    expectFailure(dir.file("big.raw"), InputFormat::kRaw, {"big.raw", "size mismatch", "wrong dims"},
                  p);

    expectFailure(dir.file("absent.raw"), InputFormat::kRaw, {"absent.raw", "No such file"}, p);

    writeFile(dir.file("ok.raw"), bytes);
    expectFailure(dir.file("ok.raw"), InputFormat::kRaw, {"ok.raw", "overflow"},
                  raw({uint64_t(1) << 32, uint64_t(1) << 32, 1 << 20}, SampleType::kUint16));
    expectFailure(dir.file("ok.raw"), InputFormat::kRaw, {"ok.raw", "exceeds the limit"},
                  raw({uint64_t(1) << 25, 1, 1}, SampleType::kUint16));
    expectFailure(dir.file("ok.raw"), InputFormat::kRaw, {"ok.raw", "dimension y is 0"},
                  raw({17, 0, 40}, SampleType::kUint16));
    expectFailure(dir.file("ok.raw"), InputFormat::kRaw, {"raw data needs"}, std::nullopt);

    // gzip: truncated in the middle, trailer cut off, corrupted, more data than dims.
    const std::string gz = gzipBytes(bytes);
    writeFile(dir.file("half.raw.gz"), gz.substr(0, gz.size() / 2));
    expectFailure(dir.file("half.raw.gz"), InputFormat::kRaw, {"half.raw.gz", "truncated"}, p);
    writeFile(dir.file("notrailer.raw.gz"), gz.substr(0, gz.size() - 4));
    expectFailure(dir.file("notrailer.raw.gz"), InputFormat::kRaw,
                  {"notrailer.raw.gz", "truncated"}, p);
    std::string bad = gz;
    for (size_t i = bad.size() / 3; i < bad.size() / 3 + 16; ++i) bad[i] = char(~bad[i]);
    writeFile(dir.file("corrupt.raw.gz"), bad);
    expectFailure(dir.file("corrupt.raw.gz"), InputFormat::kRaw, {"corrupt.raw.gz", "corrupt"}, p);
    writeFile(dir.file("long.raw.gz"), gzipBytes(bytes + "extra"));
    expectFailure(dir.file("long.raw.gz"), InputFormat::kRaw,
                  {"long.raw.gz", "5 bytes more", "wrong dims"}, p);
    // Bytes after the end of the gzip stream (not another gzip member) are refused, as gzip -t
    // warns of them; a second member is data (tested above).
    writeFile(dir.file("garbage.raw.gz"), gz + std::string(7, '\0'));
    expectFailure(dir.file("garbage.raw.gz"), InputFormat::kRaw,
                  {"garbage.raw.gz", "7 bytes after the end of the compressed stream"}, p);
    writeFile(dir.file("text.raw.gz"), gz + "not gzip");
    expectFailure(dir.file("text.raw.gz"), InputFormat::kRaw,
                  {"text.raw.gz", "8 bytes after the end", "trailing garbage"}, p);
    // A gzip file named .raw: the size check fails and says why.
    writeFile(dir.file("hidden.raw"), gz);
    expectFailure(dir.file("hidden.raw"), InputFormat::kRaw, {"hidden.raw", "gzip"}, p);
}

}  // namespace
}  // namespace vmdsm::volume
