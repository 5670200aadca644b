// MetaImage importer: .mhd + data file, .mha (LOCAL), zlib compression, MSB byte order, ASCII,
// HeaderSize, and broken headers.
#include <gtest/gtest.h>

#include "import_test_util.h"

namespace vmdsm::volume {
namespace {

using namespace testutil;

TEST(ImportMetaImage, MhdAndMhaEveryTypeBothByteOrders) {
    TempDir dir;
    for (SampleType t : {SampleType::kUint8, SampleType::kInt8, SampleType::kUint16,
                         SampleType::kInt16, SampleType::kUint32, SampleType::kFloat32,
                         SampleType::kFloat64})
        for (ByteOrder o : {ByteOrder::kLittle, ByteOrder::kBig})
            for (bool compressed : {false, true}) {
                SCOPED_TRACE(std::string(sampleTypeName(t)) + " " +
                             std::string(byteOrderName(o)) + (compressed ? " zlib" : ""));
                const Synthetic s = makeSynthetic({33, 17, 36}, t, uint32_t(t) * 3 + 1);
                std::string payload = sampleBytes(s, o);
                if (compressed) payload = deflateBytes(payload, /*gzip=*/false);
                writeFile(dir.file("v.zraw"), payload);
                writeFile(dir.file("v.mhd"), mhdHeader(s, o, compressed, "v.zraw"));
                importAndCheck(dir.file("v.mhd"), InputFormat::kAuto, s);
                writeFile(dir.file("v.mha"), mhdHeader(s, o, compressed, "LOCAL") + payload);
                importAndCheck(dir.file("v.mha"), InputFormat::kAuto, s);
            }
}

TEST(ImportMetaImage, SpacingHeaderSizeAndAscii) {
    TempDir dir;
    const Synthetic s = makeSynthetic({10, 11, 12}, SampleType::kInt16, 9);
    writeFile(dir.file("v.raw"), std::string(64, 'h') + sampleBytes(s, ByteOrder::kLittle));
    writeFile(dir.file("hs.mhd"), mhdHeader(s, ByteOrder::kLittle, false, "v.raw", "HeaderSize = 64\n"));
    importAndCheck(dir.file("hs.mhd"), InputFormat::kMetaImage, s);
    writeFile(dir.file("end.mhd"), mhdHeader(s, ByteOrder::kLittle, false, "v.raw", "HeaderSize = -1\n"));
    importAndCheck(dir.file("end.mhd"), InputFormat::kMetaImage, s);
    auto src = importMetaImage(dir.file("end.mhd"));
    ASSERT_TRUE(src.ok());
    EXPECT_DOUBLE_EQ(src->spacing[0], 1.5);
    EXPECT_DOUBLE_EQ(src->spacing[1], 1.25);
    EXPECT_DOUBLE_EQ(src->spacing[2], 3.0);
    EXPECT_EQ(src->fileOffset, 64u);

    std::string h = mhdHeader(s, ByteOrder::kLittle, false, "LOCAL");
    h.replace(h.find("BinaryData = True"), 17, "BinaryData = False");
    writeFile(dir.file("ascii.mha"), h + asciiValues(s));
    importAndCheck(dir.file("ascii.mha"), InputFormat::kMetaImage, s);
}

// Orientation: TransformMatrix (axis i's direction, then j's, then k's, as ITK reads it) scaled
// by ElementSpacing (1.5 1.25 3), and Offset (or Position/Origin), checked against transforms
// worked out by hand.
TEST(ImportMetaImage, OrientationFromTransformMatrixAndOffset) {
    TempDir dir;
    const Synthetic s = makeSynthetic({6, 5, 4}, SampleType::kInt16, 3);
    writeFile(dir.file("v.raw"), sampleBytes(s, ByteOrder::kLittle));
    auto load = [&](const std::string& name, const std::string& fields) {
        writeFile(dir.file(name), mhdHeader(s, ByteOrder::kLittle, false, "v.raw", fields));
        return importMetaImage(dir.file(name));
    };
    // A 90° rotation about z: i → +y, j → −x.
    auto rot = load("rot.mhd", "TransformMatrix = 0 1 0 -1 0 0 0 0 1\nOffset = 5 6 7\n"
                               "AnatomicalOrientation = RAI\n");
    ASSERT_TRUE(rot.ok()) << rot.message();
    ASSERT_TRUE(rot->indexToWorld.has_value());
    EXPECT_EQ(rot->indexToWorld->space, "LPS");
    expectTransform(*rot->indexToWorld, {{{0, -1.25, 0, 5}, {1.5, 0, 0, 6}, {0, 0, 3, 7}}});
    EXPECT_GT(rot->indexToWorld->determinant(), 0);
    importAndCheck(dir.file("rot.mhd"), InputFormat::kMetaImage, s);
    // Oblique: 30° about x (j and k tilted), Position as the offset's other name.
    const double c = std::cos(M_PI / 6), sn = std::sin(M_PI / 6);
    char buf[256];
    std::snprintf(buf, sizeof buf, "TransformMatrix = 1 0 0 0 %.17g %.17g 0 %.17g %.17g\n"
                                   "Position = -1 -2 -3\n", c, sn, -sn, c);
    auto obl = load("oblique.mha", buf);
    ASSERT_TRUE(obl.ok()) << obl.message();
    expectTransform(*obl->indexToWorld, {{{1.5, 0, 0, -1},
                                          {0, 1.25 * c, -3 * sn, -2},
                                          {0, 1.25 * sn, 3 * c, -3}}});
    EXPECT_NEAR(obl->spacing[1], 1.25, 1e-12);
    // Flipped: k reversed; a negative determinant. Origin as a third name.
    auto flip = load("flip.mhd", "TransformMatrix = 1 0 0 0 1 0 0 0 -1\nOrigin = 0 0 9\n");
    ASSERT_TRUE(flip.ok()) << flip.message();
    expectTransform(*flip->indexToWorld, {{{1.5, 0, 0, 0}, {0, 1.25, 0, 0}, {0, 0, -3, 9}}});
    EXPECT_LT(flip->indexToWorld->determinant(), 0);
    // Offset alone: axis-aligned, moved.
    auto moved = load("moved.mhd", "Offset = 1 2 3\n");
    ASSERT_TRUE(moved.ok()) << moved.message();
    expectTransform(*moved->indexToWorld, {{{1.5, 0, 0, 1}, {0, 1.25, 0, 2}, {0, 0, 3, 3}}});
    // Neither: no orientation.
    auto plain = load("plain.mhd", "");
    ASSERT_TRUE(plain.ok()) << plain.message();
    EXPECT_FALSE(plain->indexToWorld.has_value());
    // Into the .vmdsm header and back.
    auto r = brickVolume(*obl, dir.file("o.vmdsm"), quietOptions());
    ASSERT_TRUE(r.ok()) << r.message();
    auto vol = BrickedVolume::open(dir.file("o.vmdsm"));
    ASSERT_TRUE(vol.ok()) << vol.message();
    ASSERT_TRUE(vol->header().indexToWorld.has_value());
    EXPECT_EQ(*vol->header().indexToWorld, *obl->indexToWorld);

    // Bad orientations: refused naming the file and the field.
    auto bad = [&](const std::string& name, const std::string& fields,
                   const std::vector<std::string>& needles) {
        writeFile(dir.file(name), mhdHeader(s, ByteOrder::kLittle, false, "v.raw", fields));
        std::vector<std::string> n = needles;
        n.push_back(name);
        expectFailure(dir.file(name), InputFormat::kMetaImage, n);
    };
    bad("singular.mhd", "TransformMatrix = 1 0 0 1 0 0 0 0 1\n", {"TransformMatrix", "singular"});
    bad("nan.mhd", "TransformMatrix = 1 0 0 0 nan 0 0 0 1\n", {"TransformMatrix", "nan"});
    bad("inf.mhd", "Offset = 0 inf 0\n", {"Offset", "inf"});
    bad("eight.mhd", "TransformMatrix = 1 0 0 0 1 0 0 0\n",
        {"TransformMatrix has 8 values, expected 9"});
    std::string zero = mhdHeader(s, ByteOrder::kLittle, false, "v.raw", "Offset = 0 0 0\n");
    zero.replace(zero.find("ElementSpacing = 1.5"), 20, "ElementSpacing = 0.0");
    writeFile(dir.file("zero.mhd"), zero);
    expectFailure(dir.file("zero.mhd"), InputFormat::kMetaImage,
                  {"zero.mhd", "ElementSpacing", "zero or negative spacing"});
}

TEST(ImportMetaImage, BrokenFiles) {
    TempDir dir;
    const Synthetic s = makeSynthetic({8, 8, 8}, SampleType::kFloat32);
    const std::string bytes = sampleBytes(s, ByteOrder::kLittle);
    writeFile(dir.file("v.raw"), bytes);
    auto header = [&](const std::string& from, const std::string& to) {
        std::string h = mhdHeader(s, ByteOrder::kLittle, false, "v.raw");
        const size_t at = h.find(from);
        EXPECT_NE(at, std::string::npos) << from;
        return h.replace(at, from.size(), to);
    };
    writeFile(dir.file("type.mhd"), header("MET_FLOAT", "MET_LONG_LONG"));
    expectFailure(dir.file("type.mhd"), InputFormat::kMetaImage, {"type.mhd", "MET_LONG_LONG"});
    writeFile(dir.file("nd.mhd"), header("NDims = 3", "NDims = 4"));
    expectFailure(dir.file("nd.mhd"), InputFormat::kMetaImage, {"nd.mhd", "NDims = 4"});
    writeFile(dir.file("list.mhd"), header("ElementDataFile = v.raw", "ElementDataFile = LIST"));
    expectFailure(dir.file("list.mhd"), InputFormat::kMetaImage, {"list.mhd", "several files"});
    writeFile(dir.file("gone.mhd"), header("ElementDataFile = v.raw", "ElementDataFile = gone.raw"));
    expectFailure(dir.file("gone.mhd"), InputFormat::kMetaImage, {"gone.raw"});
    writeFile(dir.file("dims.mhd"), header("DimSize = 8 8 8", "DimSize = 8 8 9"));
    expectFailure(dir.file("dims.mhd"), InputFormat::kMetaImage, {"v.raw", "truncated"});
    writeFile(dir.file("chan.mhd"),
              header("ElementType", "ElementNumberOfChannels = 3\nElementType"));
    expectFailure(dir.file("chan.mhd"), InputFormat::kMetaImage, {"chan.mhd", "Channels = 3"});
    writeFile(dir.file("nofile.mhd"), "ObjectType = Image\nNDims = 3\nDimSize = 8 8 8\n");
    expectFailure(dir.file("nofile.mhd"), InputFormat::kMetaImage, {"nofile.mhd", "ElementDataFile"});
    writeFile(dir.file("junk.mhd"), "this is not a header\n");
    expectFailure(dir.file("junk.mhd"), InputFormat::kMetaImage, {"junk.mhd", "not a MetaImage"});
    // Compressed data cut short.
    writeFile(dir.file("v.zraw"), deflateBytes(bytes, false).substr(0, 300));
    writeFile(dir.file("z.mhd"), mhdHeader(s, ByteOrder::kLittle, true, "v.zraw"));
    expectFailure(dir.file("z.mhd"), InputFormat::kMetaImage, {"v.zraw", "truncated"});
    // Inf in float data.
    Synthetic f = s;
    f.v[100] = INFINITY;
    writeFile(dir.file("inf.mha"), mhdHeader(f, ByteOrder::kLittle, false, "LOCAL") +
                                       sampleBytes(f, ByteOrder::kLittle));
    expectFailure(dir.file("inf.mha"), InputFormat::kMetaImage, {"inf.mha", "voxel (4, 4, 1)", "infinite"});
}

}  // namespace
}  // namespace vmdsm::volume
