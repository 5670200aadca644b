// TIFF importer: multi-page files and directories of single-page files written by libtiff itself
// from a known volume (every sample type, strips of uneven height, tiles that overhang the edge,
// no/LZW/deflate compression), checked voxel for voxel through the bricker; and bad stacks
// (mismatched pages or files, a corrupt or truncated page, RGB, non-TIFF files, an empty
// directory), each refused naming the file and the reason with nothing left behind.
#include <gtest/gtest.h>
#include <tiffio.h>

#include "import_test_util.h"

namespace vmdsm::volume {
namespace {

using namespace testutil;

struct TiffOptions {
    uint16_t compression = COMPRESSION_NONE;
    uint32_t rowsPerStrip = 5;  // 0: tiled
    uint32_t tile = 16;
    uint16_t samplesPerPixel = 1;
};

uint16_t sampleFormat(SampleType t) {
    if (isFloatSample(t)) return SAMPLEFORMAT_IEEEFP;
    switch (t) {
        case SampleType::kInt8:
        case SampleType::kInt16:
        case SampleType::kInt32: return SAMPLEFORMAT_INT;
        default: return SAMPLEFORMAT_UINT;
    }
}

// Writes z-slices [z0, z1) of `s` as pages of one TIFF file.
void writeTiff(const std::string& path, const Synthetic& s, const TiffOptions& o, uint64_t z0,
               uint64_t z1) {
    TIFF* t = TIFFOpen(path.c_str(), "w");
    ASSERT_NE(t, nullptr) << path;
    const std::string bytes = sampleBytes(s, std::endian::native == std::endian::little
                                                 ? ByteOrder::kLittle
                                                 : ByteOrder::kBig);
    const uint64_t ss = sampleSize(s.type);
    const uint64_t rowBytes = s.dims[0] * ss * o.samplesPerPixel;
    for (uint64_t z = z0; z < z1; ++z) {
        TIFFSetField(t, TIFFTAG_IMAGEWIDTH, uint32_t(s.dims[0]));
        TIFFSetField(t, TIFFTAG_IMAGELENGTH, uint32_t(s.dims[1]));
        TIFFSetField(t, TIFFTAG_SAMPLESPERPIXEL, o.samplesPerPixel);
        TIFFSetField(t, TIFFTAG_BITSPERSAMPLE, uint16_t(8 * ss));
        TIFFSetField(t, TIFFTAG_SAMPLEFORMAT, sampleFormat(s.type));
        TIFFSetField(t, TIFFTAG_PHOTOMETRIC,
                     o.samplesPerPixel == 3 ? PHOTOMETRIC_RGB : PHOTOMETRIC_MINISBLACK);
        TIFFSetField(t, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
        TIFFSetField(t, TIFFTAG_COMPRESSION, o.compression);
        if (z1 - z0 > 1) {
            TIFFSetField(t, TIFFTAG_SUBFILETYPE, FILETYPE_PAGE);
            TIFFSetField(t, TIFFTAG_PAGENUMBER, uint16_t(z - z0), uint16_t(z1 - z0));
        }
        // The page as the file stores it (samplesPerPixel copies of each sample).
        std::string page(s.dims[1] * rowBytes, '\0');
        for (uint64_t i = 0; i < s.dims[0] * s.dims[1]; ++i)
            for (uint16_t c = 0; c < o.samplesPerPixel; ++c)
                std::memcpy(page.data() + (i * o.samplesPerPixel + c) * ss,
                            bytes.data() + (z * s.dims[0] * s.dims[1] + i) * ss, ss);
        if (o.rowsPerStrip) {
            TIFFSetField(t, TIFFTAG_ROWSPERSTRIP, o.rowsPerStrip);
            for (uint32_t y = 0; y < s.dims[1]; ++y)
                ASSERT_EQ(TIFFWriteScanline(t, page.data() + y * rowBytes, y, 0), 1);
        } else {
            TIFFSetField(t, TIFFTAG_TILEWIDTH, o.tile);
            TIFFSetField(t, TIFFTAG_TILELENGTH, o.tile);
            std::string tile(o.tile * o.tile * ss * o.samplesPerPixel, '\0');
            const uint64_t tileRow = o.tile * ss * o.samplesPerPixel;
            for (uint32_t ty = 0; ty < s.dims[1]; ty += o.tile)
                for (uint32_t tx = 0; tx < s.dims[0]; tx += o.tile) {
                    std::fill(tile.begin(), tile.end(), '\x5a');  // overhang: junk, not read
                    for (uint32_t r = 0; r < o.tile && ty + r < s.dims[1]; ++r) {
                        const uint64_t w = std::min<uint64_t>(o.tile, s.dims[0] - tx);
                        std::memcpy(tile.data() + r * tileRow,
                                    page.data() + (ty + r) * rowBytes + tx * ss * o.samplesPerPixel,
                                    w * ss * o.samplesPerPixel);
                    }
                    ASSERT_GE(TIFFWriteTile(t, tile.data(), tx, ty, 0, 0), 0);
                }
        }
        ASSERT_EQ(TIFFWriteDirectory(t), 1);
    }
    TIFFClose(t);
}

void writeTiff(const std::string& path, const Synthetic& s, const TiffOptions& o = {}) {
    writeTiff(path, s, o, 0, s.dims[2]);
}

// One single-page file per slice, named stem<z+1>.tif without zero padding (so that natural
// order differs from byte order past 9 slices).
void writeTiffDirectory(const fs::path& dir, const Synthetic& s, const TiffOptions& o = {}) {
    fs::create_directories(dir);
    for (uint64_t z = 0; z < s.dims[2]; ++z)
        writeTiff((dir / ("slice" + std::to_string(z + 1) + ".tif")).string(), s, o, z, z + 1);
}

TEST(ImportTiff, MultiPageEveryTypeStripsAndTiles) {
    TempDir dir;
    for (SampleType t : {SampleType::kUint8, SampleType::kInt8, SampleType::kUint16,
                         SampleType::kInt16, SampleType::kUint32, SampleType::kInt32,
                         SampleType::kFloat32, SampleType::kFloat64}) {
        SCOPED_TRACE(sampleTypeName(t));
        const Synthetic s = makeSynthetic({21, 19, 34}, t, uint32_t(t) + 70);
        writeTiff(dir.file("strips.tif"), s);  // 5-row strips: the last one is 4 rows
        importAndCheck(dir.file("strips.tif"), InputFormat::kAuto, s);
        TiffOptions tiled;
        tiled.rowsPerStrip = 0;
        tiled.compression = COMPRESSION_ADOBE_DEFLATE;
        writeTiff(dir.file("tiles.tiff"), s, tiled);  // 16² tiles overhang 21 x 19
        importAndCheck(dir.file("tiles.tiff"), InputFormat::kAuto, s);
    }
    const Synthetic s = makeSynthetic({40, 33, 36}, SampleType::kUint16, 5);
    TiffOptions lzw;
    lzw.compression = COMPRESSION_LZW;
    lzw.rowsPerStrip = 7;
    writeTiff(dir.file("lzw.stack"), s, lzw);  // found by its contents
    importAndCheck(dir.file("lzw.stack"), InputFormat::kAuto, s);
    auto src = importTiff(dir.file("lzw.stack"));
    ASSERT_TRUE(src.ok()) << src.message();
    EXPECT_EQ(src->format, "tiff");
    EXPECT_NE(src->describe().find("libtiff, 36 pages"), std::string::npos) << src->describe();
    EXPECT_EQ(src->toJson()["encoding"], "decoded");
    // The plan counts the decoder: one page and more.
    EXPECT_GE(src->decoderBytes, 40u * 33 * 2);
}

TEST(ImportTiff, DirectoryOfSlicesInNaturalOrder) {
    TempDir dir;
    const Synthetic s = makeSynthetic({23, 17, 12}, SampleType::kFloat32, 9);
    writeTiffDirectory(dir.path() / "stack", s);
    writeFile(dir.file("stack/README.txt"), "not a slice");  // other files are ignored
    importAndCheck(dir.file("stack"), InputFormat::kAuto, s);
    TiffOptions tiled;
    tiled.rowsPerStrip = 0;
    tiled.tile = 32;
    tiled.compression = COMPRESSION_LZW;
    writeTiffDirectory(dir.path() / "tiled", s, tiled);
    importAndCheck(dir.file("tiled"), InputFormat::kTiff, s);
    // A small memory bound still works: the decoder holds one page at a time.
    BrickerOptions o = quietOptions(1);
    o.memoryBytes = uint64_t(48) << 20;
    importAndCheck(dir.file("tiled"), InputFormat::kTiff, s, std::nullopt, o);
}

TEST(ImportTiff, BadStacksFailClearly) {
    TempDir dir;
    const Synthetic s = makeSynthetic({20, 18, 6}, SampleType::kUint16, 3);

    // A directory with one slice of other dims, and one of another type.
    writeTiffDirectory(dir.path() / "dims", s);
    writeTiff(dir.file("dims/slice4.tif"), makeSynthetic({20, 17, 1}, SampleType::kUint16), {});
    expectFailure(dir.file("dims"), InputFormat::kAuto,
                  {"slice4.tif", "20 x 17 uint16", "slice1.tif is 20 x 18 uint16", "must match"});
    writeTiffDirectory(dir.path() / "type", s);
    writeTiff(dir.file("type/slice2.tif"), makeSynthetic({20, 18, 1}, SampleType::kUint8), {});
    expectFailure(dir.file("type"), InputFormat::kAuto, {"slice2.tif", "20 x 18 uint8"});

    // A page of another type appended to a multi-page file.
    writeTiff(dir.file("mixed.tif"), s);
    {
        TIFF* w = TIFFOpen(dir.file("mixed.tif").c_str(), "a");
        ASSERT_NE(w, nullptr);
        const Synthetic f = makeSynthetic({20, 18, 1}, SampleType::kFloat32);
        TIFFSetField(w, TIFFTAG_IMAGEWIDTH, 20u);
        TIFFSetField(w, TIFFTAG_IMAGELENGTH, 18u);
        TIFFSetField(w, TIFFTAG_BITSPERSAMPLE, uint16_t(32));
        TIFFSetField(w, TIFFTAG_SAMPLEFORMAT, uint16_t(SAMPLEFORMAT_IEEEFP));
        TIFFSetField(w, TIFFTAG_SAMPLESPERPIXEL, uint16_t(1));
        TIFFSetField(w, TIFFTAG_PHOTOMETRIC, uint16_t(PHOTOMETRIC_MINISBLACK));
        TIFFSetField(w, TIFFTAG_ROWSPERSTRIP, 18u);
        const std::string b = sampleBytes(f, ByteOrder::kLittle);
        ASSERT_GT(TIFFWriteEncodedStrip(w, 0, const_cast<char*>(b.data()), tmsize_t(b.size())), 0);
        TIFFClose(w);
    }
    expectFailure(dir.file("mixed.tif"), InputFormat::kAuto,
                  {"mixed.tif", "page 6 is 20 x 18 float32", "page 0 is 20 x 18 uint16"});

    // A corrupt page: the deflate data of page 3 overwritten with garbage.
    TiffOptions deflate;
    deflate.compression = COMPRESSION_ADOBE_DEFLATE;
    writeTiff(dir.file("corrupt.tif"), s, deflate);
    {
        TIFF* t = TIFFOpen(dir.file("corrupt.tif").c_str(), "r");
        ASSERT_NE(t, nullptr);
        ASSERT_TRUE(TIFFSetDirectory(t, 3));
        const uint64_t off = TIFFGetStrileOffset(t, 0), n = TIFFGetStrileByteCount(t, 0);
        TIFFClose(t);
        std::string bytes = readFile(dir.file("corrupt.tif"));
        ASSERT_LT(off + n, bytes.size());
        for (uint64_t i = 0; i < n; ++i) bytes[off + i] = char(0xff - i);
        writeFile(dir.file("corrupt.tif"), bytes);
    }
    expectFailure(dir.file("corrupt.tif"), InputFormat::kAuto,
                  {"corrupt.tif", "page 3", "corrupt or truncated strip 0", "libtiff"});

    // A file cut off inside the last page (libtiff writes each page's data, then its
    // directory): the directory that page 4 points to is gone.
    writeTiff(dir.file("cut.tif"), s);
    {
        TIFF* t = TIFFOpen(dir.file("cut.tif").c_str(), "r");
        ASSERT_NE(t, nullptr);
        ASSERT_TRUE(TIFFSetDirectory(t, 5));
        const uint64_t off = TIFFGetStrileOffset(t, 1);
        TIFFClose(t);
        ASSERT_GT(off, 0u);
        fs::resize_file(dir.file("cut.tif"), off + 10);
    }
    expectFailure(dir.file("cut.tif"), InputFormat::kAuto,
                  {"cut.tif", "cannot read the directory after page 4", "libtiff"});

    // RGB pages, a file that is not a TIFF, a multi-page file in a directory, no slices at all.
    TiffOptions rgb;
    rgb.samplesPerPixel = 3;
    writeTiff(dir.file("rgb.tif"), makeSynthetic({8, 8, 2}, SampleType::kUint8), rgb);
    expectFailure(dir.file("rgb.tif"), InputFormat::kAuto, {"rgb.tif", "3 samples per pixel"});
    writeTiffDirectory(dir.path() / "junk", s);
    writeFile(dir.file("junk/slice3.tif"), "this is not a TIFF file");
    expectFailure(dir.file("junk"), InputFormat::kAuto,
                  {"slice3.tif", "not a readable TIFF", "file 3 of 6"});
    writeTiffDirectory(dir.path() / "multi", s);
    writeTiff(dir.file("multi/slice2.tif"), makeSynthetic({20, 18, 2}, SampleType::kUint16), {});
    expectFailure(dir.file("multi"), InputFormat::kAuto, {"slice2.tif", "more than one page"});
    fs::create_directories(dir.path() / "empty");
    writeFile(dir.file("empty/notes.txt"), "x");
    expectFailure(dir.file("empty"), InputFormat::kTiff, {"empty", "no .tif or .tiff files"});
    expectFailure(dir.file("nothere.tif"), InputFormat::kAuto, {"nothere.tif", "no such file"});
}

}  // namespace
}  // namespace vmdsm::volume
