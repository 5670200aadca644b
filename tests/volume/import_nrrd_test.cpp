// NRRD importer: attached and detached headers, raw / gzip / ascii encodings, byte and line
// skips, both byte orders, spacing, and broken headers. (No NRRD file is among the shared
// datasets; headsq's README quotes the NRRD header of its original, which the first test uses.)
#include <gtest/gtest.h>

#include "import_test_util.h"

namespace vmdsm::volume {
namespace {

using namespace testutil;

TEST(ImportNrrd, HeadSqWithItsOriginalDetachedHeader) {
    const std::string data = datasetPath("headsq_ct_int16/headsq_64x64x93_int16_le.raw.gz");
    VMDSM_REQUIRE_DATASET(data);
    TempDir dir;
    // The header the README quotes (sizes 64 64 93, spacings 3.2 3.2 1.5, short, little), with
    // the gzip encoding of the shared file.
    writeFile(dir.file("headsq.nhdr"),
              "NRRD0004\ntype: short\ndimension: 3\nsizes: 64 64 93\nspacings: 3.2 3.2 1.5\n"
              "encoding: gzip\nendian: little\ndata file: " + data + "\n");
    auto src = importNrrd(dir.file("headsq.nhdr"));
    ASSERT_TRUE(src.ok()) << src.message();
    EXPECT_EQ(src->dataPath, data);
    EXPECT_DOUBLE_EQ(src->spacing[0], 3.2);
    EXPECT_DOUBLE_EQ(src->spacing[2], 1.5);
    auto r = brickVolume(*src, dir.file("h.vmdsm"), quietOptions());
    ASSERT_TRUE(r.ok()) << r.message();
    auto vol = BrickedVolume::open(dir.file("h.vmdsm"));
    ASSERT_TRUE(vol.ok());
    EXPECT_EQ(statsOf(*vol).sha256,
              "35b0a0101e612dc83ff56295b09e1ac95c8462198def11a8db1297f8aed3e5f6");
    EXPECT_DOUBLE_EQ(vol->header().spacing[1], 3.2);
}

TEST(ImportNrrd, AttachedAndDetachedEveryEncodingAndType) {
    TempDir dir;
    for (SampleType t : {SampleType::kUint8, SampleType::kInt8, SampleType::kUint16,
                         SampleType::kInt16, SampleType::kInt32, SampleType::kFloat32,
                         SampleType::kFloat64})
        for (ByteOrder o : {ByteOrder::kLittle, ByteOrder::kBig})
            for (const char* enc : {"raw", "gzip", "ascii"}) {
                if (std::string(enc) == "ascii" && o == ByteOrder::kBig) continue;
                SCOPED_TRACE(std::string(sampleTypeName(t)) + " " +
                             std::string(byteOrderName(o)) + " " + enc);
                const Synthetic s = makeSynthetic({13, 34, 33}, t, uint32_t(t) + 17);
                std::string payload = std::string(enc) == "ascii" ? asciiValues(s)
                                                                  : sampleBytes(s, o);
                if (std::string(enc) == "gzip") payload = gzipBytes(payload);
                writeFile(dir.file("a.nrrd"), nrrdHeader(s, enc, o) + "\n" + payload);
                importAndCheck(dir.file("a.nrrd"), InputFormat::kAuto, s);
                writeFile(dir.file("d.data"), payload);
                writeFile(dir.file("d.nhdr"), nrrdHeader(s, enc, o, "data file: d.data\n"));
                importAndCheck(dir.file("d.nhdr"), InputFormat::kAuto, s);
            }
}

TEST(ImportNrrd, SkipsAndSpacing) {
    TempDir dir;
    const Synthetic s = makeSynthetic({20, 7, 35}, SampleType::kUint16, 4);
    const std::string bytes = sampleBytes(s, ByteOrder::kBig);
    // Byte skip on raw data, counted in the file.
    writeFile(dir.file("skip.raw"), std::string(100, 'x') + bytes);
    writeFile(dir.file("skip.nhdr"),
              nrrdHeader(s, "raw", ByteOrder::kBig, "data file: skip.raw\nbyte skip: 100\n"));
    importAndCheck(dir.file("skip.nhdr"), InputFormat::kNrrd, s);
    // byte skip -1: the data is at the end of the file.
    writeFile(dir.file("end.raw"), std::string(77, 'y') + bytes);
    writeFile(dir.file("end.nhdr"),
              nrrdHeader(s, "raw", ByteOrder::kBig, "data file: end.raw\nbyte skip: -1\n"));
    importAndCheck(dir.file("end.nhdr"), InputFormat::kNrrd, s);
    // Line skip, then byte skip in the decompressed stream (gzip).
    writeFile(dir.file("lines.gz"), "line one\nline two\n" + gzipBytes("12345" + bytes));
    writeFile(dir.file("lines.nhdr"),
              nrrdHeader(s, "gzip", ByteOrder::kBig,
                         "data file: lines.gz\nline skip: 2\nbyte skip: 5\n"));
    importAndCheck(dir.file("lines.nhdr"), InputFormat::kNrrd, s);
    auto src = importNrrd(dir.file("lines.nhdr"));
    ASSERT_TRUE(src.ok());
    EXPECT_DOUBLE_EQ(src->spacing[0], 0.5);
    EXPECT_DOUBLE_EQ(src->spacing[1], 0.75);
    EXPECT_DOUBLE_EQ(src->spacing[2], 2.0);

    // Spacing from space directions.
    std::string h = "NRRD0005\ntype: ushort\ndimension: 3\nspace: left-posterior-superior\n"
                    "sizes: 20 7 35\nspace directions: (0,3,0) (0.6,0,0.8) (0,0,-2.5)\n"
                    "endian: big\nencoding: raw\n\n";
    writeFile(dir.file("dirs.nrrd"), h + bytes);
    src = importNrrd(dir.file("dirs.nrrd"));
    ASSERT_TRUE(src.ok()) << src.message();
    EXPECT_DOUBLE_EQ(src->spacing[0], 3.0);
    EXPECT_DOUBLE_EQ(src->spacing[1], 1.0);
    EXPECT_DOUBLE_EQ(src->spacing[2], 2.5);
    importAndCheck(dir.file("dirs.nrrd"), InputFormat::kNrrd, s);
}

// Orientation: space directions and space origin become the index-to-world transform in LPS
// (RAS: x and y negated; LAS: y negated), checked against transforms worked out by hand.
TEST(ImportNrrd, OrientationFromSpaceDirections) {
    TempDir dir;
    const Synthetic s = makeSynthetic({6, 5, 4}, SampleType::kUint8, 2);
    const std::string bytes = sampleBytes(s, ByteOrder::kLittle);
    auto load = [&](const std::string& name, const std::string& fields, uint64_t steps = 1) {
        std::string h = "NRRD0005\ntype: uchar\ndimension: " + std::string(steps > 1 ? "4" : "3") +
                        "\nsizes: 6 5 4" + (steps > 1 ? " " + std::to_string(steps) : "") +
                        "\nencoding: raw\n" + fields + "\n";
        std::string data;
        for (uint64_t t = 0; t < steps; ++t) data += bytes;
        writeFile(dir.file(name), h + data);
        return importNrrd(dir.file(name));
    };
    // Oblique in RAS: 30° about z, spacings 0.8, 0.9, 2.5, origin (10, −20, 30). In LPS the
    // x and y rows are negated (the same transform as the NIfTI sform test).
    const double c30 = std::cos(M_PI / 6), s30 = std::sin(M_PI / 6);
    char buf[512];
    std::snprintf(buf, sizeof buf,
                  "space: right-anterior-superior\nspace directions: (%.17g,%.17g,0) "
                  "(%.17g,%.17g,0) (0,0,2.5)\nspace origin: (10,-20,30)\n",
                  0.8 * c30, 0.8 * s30, -0.9 * s30, 0.9 * c30);
    auto ras = load("ras.nrrd", buf);
    ASSERT_TRUE(ras.ok()) << ras.message();
    ASSERT_TRUE(ras->indexToWorld.has_value());
    EXPECT_EQ(ras->indexToWorld->space, "LPS");
    expectTransform(*ras->indexToWorld, {{{-0.69282032, 0.45, 0, -10},
                                          {-0.4, -0.77942286, 0, 20},
                                          {0, 0, 2.5, 30}}});
    EXPECT_NEAR(ras->spacing[0], 0.8, 1e-12);
    EXPECT_NEAR(ras->spacing[1], 0.9, 1e-12);
    EXPECT_NEAR(ras->spacing[2], 2.5, 1e-12);
    EXPECT_GT(ras->indexToWorld->determinant(), 0);
    importAndCheck(dir.file("ras.nrrd"), InputFormat::kNrrd, s);

    // Flipped (i and j swapped) in LPS: kept as written; a negative determinant.
    auto flip = load("flip.nrrd", "space: LPS\nspace directions: (0,0.8,0) (0.9,0,0) (0,0,2.5)\n"
                                  "space origin: (1,2,3)\n");
    ASSERT_TRUE(flip.ok()) << flip.message();
    expectTransform(*flip->indexToWorld, {{{0, 0.9, 0, 1}, {0.8, 0, 0, 2}, {0, 0, 2.5, 3}}});
    EXPECT_LT(flip->indexToWorld->determinant(), 0);
    // LAS: y negated; no origin: voxel 0 at the world origin.
    auto las = load("las.nrrd", "space: left-anterior-superior\n"
                                "space directions: (1,0,0) (0,2,0) (0,0,3)\n");
    ASSERT_TRUE(las.ok()) << las.message();
    expectTransform(*las->indexToWorld, {{{1, 0, 0, 0}, {0, -2, 0, 0}, {0, 0, 3, 0}}});
    // A space that is not anatomical is kept and named; "spacings" beside directions ignored.
    auto xyz = load("xyz.nrrd", "space: scanner-xyz\nspace directions: (1,0,0) (0,1,1) (0,0,2)\n"
                                "space origin: (0,0,-4)\n");
    ASSERT_TRUE(xyz.ok()) << xyz.message();
    EXPECT_EQ(xyz->indexToWorld->space, "scanner-xyz");
    expectTransform(*xyz->indexToWorld, {{{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 1, 2, -4}}});
    EXPECT_NEAR(xyz->spacing[1], std::sqrt(2.0), 1e-12);
    // 4-D: the time axis's direction is "none"; every step gets the one transform.
    auto four = load("four.nrrd", "space: RAS\nspace directions: (2,0,0) (0,2,0) (0,0,2) none\n"
                                  "kinds: domain domain domain list\n", 3);
    ASSERT_TRUE(four.ok()) << four.message();
    EXPECT_EQ(four->timesteps, 3u);
    expectTransform(*four->indexToWorld, {{{-2, 0, 0, 0}, {0, -2, 0, 0}, {0, 0, 2, 0}}});
    // Without space directions: spacing only, no orientation.
    auto plain = load("plain.nrrd", "spacings: 1 2 3\n");
    ASSERT_TRUE(plain.ok()) << plain.message();
    EXPECT_FALSE(plain->indexToWorld.has_value());

    // Into the .vmdsm header and back.
    auto r = brickVolume(*ras, dir.file("ras.vmdsm"), quietOptions());
    ASSERT_TRUE(r.ok()) << r.message();
    auto vol = BrickedVolume::open(dir.file("ras.vmdsm"));
    ASSERT_TRUE(vol.ok()) << vol.message();
    ASSERT_TRUE(vol->header().indexToWorld.has_value());
    EXPECT_EQ(*vol->header().indexToWorld, *ras->indexToWorld);

    // Bad orientations: refused naming the file and the field.
    auto bad = [&](const std::string& name, const std::string& fields,
                   const std::vector<std::string>& needles) {
        std::string h = "NRRD0005\ntype: uchar\ndimension: 3\nsizes: 6 5 4\nencoding: raw\n" +
                        fields + "\n";
        writeFile(dir.file(name), h + bytes);
        std::vector<std::string> n = needles;
        n.push_back(name);
        expectFailure(dir.file(name), InputFormat::kNrrd, n);
    };
    bad("singular.nrrd", "space: LPS\nspace directions: (1,0,0) (2,0,0) (0,0,1)\n",
        {"'space directions'", "singular"});
    bad("zero.nrrd", "space: LPS\nspace directions: (1,0,0) (0,0,0) (0,0,1)\n",
        {"'space directions'", "zero vector"});
    bad("nan.nrrd", "space: LPS\nspace directions: (nan,0,0) (0,1,0) (0,0,1)\n",
        {"'space directions'", "nan"});
    bad("inf.nrrd", "space: LPS\nspace directions: (1,0,0) (0,1,0) (0,0,1)\n"
                    "space origin: (inf,0,0)\n",
        {"'space origin'", "inf"});
    bad("two.nrrd", "space: LPS\nspace directions: (1,0) (0,1) (0,0)\n",
        {"'space directions'", "2 components"});
    bad("none.nrrd", "space: LPS\nspace directions: (1,0,0) none (0,0,1)\n",
        {"axis 1 is 'none'"});
    bad("four.nrrd", "space: LPS\nspace directions: (1,0,0) (0,1,0) (0,0,1) (1,1,1)\n",
        {"more than 3 vectors"});
    bad("space.nrrd", "space: up-down-sideways\nspace directions: (1,0,0) (0,1,0) (0,0,1)\n",
        {"'space' = 'up-down-sideways'"});
}

TEST(ImportNrrd, BrokenFiles) {
    TempDir dir;
    const Synthetic s = makeSynthetic({16, 16, 16}, SampleType::kInt16);
    const std::string bytes = sampleBytes(s, ByteOrder::kLittle);
    const std::string head = nrrdHeader(s, "raw", ByteOrder::kLittle);

    writeFile(dir.file("magic.nrrd"), "NRRX0004\n" + head.substr(9) + "\n" + bytes);
    expectFailure(dir.file("magic.nrrd"), InputFormat::kNrrd, {"magic.nrrd", "bad magic"});
    for (const char* enc : {"bzip2", "hex", "zrl"}) {
        writeFile(dir.file("enc.nrrd"), nrrdHeader(s, enc, ByteOrder::kLittle) + "\n" + bytes);
        expectFailure(dir.file("enc.nrrd"), InputFormat::kNrrd,
                      {"enc.nrrd", "unsupported encoding", enc});
    }
    writeFile(dir.file("weird.nrrd"), nrrdHeader(s, "lz4", ByteOrder::kLittle) + "\n" + bytes);
    expectFailure(dir.file("weird.nrrd"), InputFormat::kNrrd,
                  {"weird.nrrd", "unsupported encoding", "lz4"});
    writeFile(dir.file("trunc.nrrd"), head + "\n" + bytes.substr(0, 1000));
    expectFailure(dir.file("trunc.nrrd"), InputFormat::kNrrd, {"trunc.nrrd", "truncated"});
    writeFile(dir.file("trunc.gz.nrrd"),
              nrrdHeader(s, "gzip", ByteOrder::kLittle) + "\n" + gzipBytes(bytes).substr(0, 900));
    expectFailure(dir.file("trunc.gz.nrrd"), InputFormat::kNrrd, {"trunc.gz.nrrd", "truncated"});
    writeFile(dir.file("long.nrrd"), head + "\n" + bytes + "zz");
    expectFailure(dir.file("long.nrrd"), InputFormat::kNrrd, {"long.nrrd", "size mismatch"});
    writeFile(dir.file("noend.nrrd"), head);
    expectFailure(dir.file("noend.nrrd"), InputFormat::kNrrd, {"noend.nrrd", "no blank line"});
    writeFile(dir.file("nodata.nhdr"), nrrdHeader(s, "raw", ByteOrder::kLittle, "data file: gone.raw\n"));
    expectFailure(dir.file("nodata.nhdr"), InputFormat::kNrrd, {"gone.raw", "No such file"});
    writeFile(dir.file("list.nhdr"), nrrdHeader(s, "raw", ByteOrder::kLittle, "data file: LIST\n"));
    expectFailure(dir.file("list.nhdr"), InputFormat::kNrrd, {"list.nhdr", "several files"});
    std::string noEndian = head;
    noEndian.erase(noEndian.find("endian: little\n"), 15);
    writeFile(dir.file("endian.nrrd"), noEndian + "\n" + bytes);
    expectFailure(dir.file("endian.nrrd"), InputFormat::kNrrd, {"endian.nrrd", "'endian' is missing"});
    std::string four = head;
    four.replace(four.find("dimension: 3"), 12, "dimension: 4");
    writeFile(dir.file("four.nrrd"), four + "\n" + bytes);
    // 4-D (a time series) needs four sizes; 5-D is refused.
    expectFailure(dir.file("four.nrrd"), InputFormat::kNrrd,
                  {"four.nrrd", "'sizes' has 3 values, expected 4"});
    std::string five = head;
    five.replace(five.find("dimension: 3"), 12, "dimension: 5");
    writeFile(dir.file("five.nrrd"), five + "\n" + bytes);
    expectFailure(dir.file("five.nrrd"), InputFormat::kNrrd, {"five.nrrd", "dimension 5"});
    std::string huge = head;
    huge.replace(huge.find("sizes: 16 16 16"), 15, "sizes: 4294967296 4294967296 4294967296");
    writeFile(dir.file("huge.nrrd"), huge + "\n" + bytes);
    expectFailure(dir.file("huge.nrrd"), InputFormat::kNrrd, {"huge.nrrd", "overflow"});
    std::string bigger = head;
    bigger.replace(bigger.find("sizes: 16 16 16"), 15, "sizes: 99999999999999999999 1 1");
    writeFile(dir.file("bigger.nrrd"), bigger + "\n" + bytes);
    expectFailure(dir.file("bigger.nrrd"), InputFormat::kNrrd, {"bigger.nrrd", "too large"});
    std::string type = head;
    type.replace(type.find("type: short"), 11, "type: int64");
    writeFile(dir.file("type.nrrd"), type + "\n" + bytes);
    expectFailure(dir.file("type.nrrd"), InputFormat::kNrrd, {"type.nrrd", "not supported"});
    // NaN in float data, found while streaming an ASCII NRRD.
    Synthetic f = makeSynthetic({5, 5, 5}, SampleType::kFloat32);
    f.v[3 + 5 * (1 + 5 * 2)] = std::nan("");
    writeFile(dir.file("nan.nrrd"), nrrdHeader(f, "ascii", ByteOrder::kLittle) + "\n" + asciiValues(f));
    expectFailure(dir.file("nan.nrrd"), InputFormat::kNrrd, {"nan.nrrd", "voxel (3, 1, 2)", "NaN"});
    writeFile(dir.file("text.nrrd"),
              nrrdHeader(f, "ascii", ByteOrder::kLittle) + "\n1 2 3 banana 5");
    expectFailure(dir.file("text.nrrd"), InputFormat::kNrrd, {"text.nrrd", "banana"});
}

}  // namespace
}  // namespace vmdsm::volume
