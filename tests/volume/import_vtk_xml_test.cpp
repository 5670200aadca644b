// VTK XML image data (.vti) importer: files from a small writer that follows VTK's layout (the
// binary header of header_type integers, vtkZLibDataCompressor blocks, base64 of inline arrays
// with the compressed header encoded on its own, appended raw data after '_'), every sample
// type, ascii / binary / appended raw / appended base64, both header types and byte orders,
// checked voxel for voxel through the bricker; the array chosen by Scalars, by position or by
// name; and broken files, each refused naming the file and the reason with nothing left behind.
#include <gtest/gtest.h>
#include <zlib.h>

#include "import_test_util.h"

namespace vmdsm::volume {
namespace {

using namespace testutil;

const char* vtiType(SampleType t) {
    switch (t) {
        case SampleType::kUint8: return "UInt8";
        case SampleType::kInt8: return "Int8";
        case SampleType::kUint16: return "UInt16";
        case SampleType::kInt16: return "Int16";
        case SampleType::kUint32: return "UInt32";
        case SampleType::kInt32: return "Int32";
        case SampleType::kFloat32: return "Float32";
        case SampleType::kFloat64: return "Float64";
    }
    return "";
}

std::string base64(const std::string& in) {
    static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    size_t i = 0;
    for (; i + 2 < in.size(); i += 3) {
        const uint32_t q = uint32_t(uint8_t(in[i])) << 16 | uint32_t(uint8_t(in[i + 1])) << 8 |
                           uint8_t(in[i + 2]);
        out += {k[q >> 18], k[(q >> 12) & 63], k[(q >> 6) & 63], k[q & 63]};
    }
    if (i + 1 == in.size()) {
        const uint32_t q = uint32_t(uint8_t(in[i])) << 16;
        out += {k[q >> 18], k[(q >> 12) & 63], '=', '='};
    } else if (i + 2 == in.size()) {
        const uint32_t q = uint32_t(uint8_t(in[i])) << 16 | uint32_t(uint8_t(in[i + 1])) << 8;
        out += {k[q >> 18], k[(q >> 12) & 63], k[(q >> 6) & 63], '='};
    }
    return out;
}

struct VtiOptions {
    std::string format = "appended";  // ascii | binary | appended
    bool appendedBase64 = false;
    bool compressed = false;
    bool header64 = false;
    bool big = false;
    uint64_t blockSize = 1000;    // small, so that there are several blocks and a partial one
    bool vectorFirst = true;      // a 3-component array before the scalars
    bool scalarsAttr = false;     // PointData Scalars="density"
    // Edits of the encoded array for broken files: compressed-size delta of block 1.
    int64_t compSizeDelta = 0;
    int64_t byteCountDelta = 0;
};

struct Encoded {
    std::string header, payload;  // binary header, data (compressed or not)
};

Encoded encodeArray(const std::string& data, const VtiOptions& o) {
    auto word = [&](uint64_t v) {
        std::string w;
        if (o.header64) appendSample(w, v, o.big);
        else appendSample(w, uint32_t(v), o.big);
        return w;
    };
    Encoded e;
    if (!o.compressed) {
        e.header = word(uint64_t(int64_t(data.size()) + o.byteCountDelta));
        e.payload = data;
        return e;
    }
    const uint64_t n = (data.size() + o.blockSize - 1) / o.blockSize;
    std::vector<std::string> blocks;
    for (uint64_t k = 0; k < n; ++k)
        blocks.push_back(deflateBytes(data.substr(k * o.blockSize, o.blockSize), /*gzip=*/false));
    e.header = word(n) + word(o.blockSize) + word(data.size() % o.blockSize);
    for (uint64_t k = 0; k < n; ++k)
        e.header += word(uint64_t(int64_t(blocks[k].size()) + (k == 1 ? o.compSizeDelta : 0)));
    for (auto& b : blocks) e.payload += b;
    return e;
}

std::string vtiFile(const Synthetic& s, const VtiOptions& o) {
    const ByteOrder order = o.big ? ByteOrder::kBig : ByteOrder::kLittle;
    struct Array {
        std::string name, type, components, ascii, bytes;
    };
    std::vector<Array> arrays;
    if (o.vectorFirst) {
        const Synthetic v = makeSynthetic({s.dims[0] * 3, s.dims[1], s.dims[2]}, SampleType::kFloat32, 99);
        arrays.push_back({"velocity", "Float32", "3", asciiValues(v), sampleBytes(v, order)});
    }
    arrays.push_back({"density", vtiType(s.type), "1", asciiValues(s), sampleBytes(s, order)});
    std::string xml = "<?xml version=\"1.0\"?>\n<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"";
    xml += o.big ? "BigEndian" : "LittleEndian";
    xml += std::string("\" header_type=\"") + (o.header64 ? "UInt64" : "UInt32") + "\"";
    if (o.compressed) xml += " compressor=\"vtkZLibDataCompressor\"";
    const std::string ext = "0 " + std::to_string(s.dims[0] - 1) + " 0 " +
                            std::to_string(s.dims[1] - 1) + " 0 " + std::to_string(s.dims[2] - 1);
    xml += ">\n  <ImageData WholeExtent=\"" + ext + "\" Origin=\"0 0 0\" Spacing=\"0.5 1.5 2\">\n";
    xml += "    <Piece Extent=\"" + ext + "\">\n      <PointData";
    if (o.scalarsAttr) xml += " Scalars=\"density\"";
    xml += ">\n";
    std::string appended;
    for (const Array& a : arrays) {
        xml += "        <DataArray type=\"" + a.type + "\" Name=\"" + a.name +
               "\" NumberOfComponents=\"" + a.components + "\" format=\"" + o.format + "\"";
        const Encoded e = encodeArray(a.bytes, o);
        if (o.format == "appended") {
            xml += " offset=\"" + std::to_string(appended.size()) + "\"/>\n";
            appended += o.appendedBase64 ? (o.compressed ? base64(e.header) + base64(e.payload)
                                                         : base64(e.header + e.payload))
                                         : e.header + e.payload;
        } else if (o.format == "ascii") {
            xml += ">\n" + a.ascii + "\n        </DataArray>\n";
        } else {
            xml += ">\n          " +
                   (o.compressed ? base64(e.header) + base64(e.payload) : base64(e.header + e.payload)) +
                   "\n        </DataArray>\n";
        }
    }
    xml += "      </PointData>\n      <CellData>\n      </CellData>\n    </Piece>\n  </ImageData>\n";
    if (o.format == "appended")
        xml += std::string("  <AppendedData encoding=\"") + (o.appendedBase64 ? "base64" : "raw") +
               "\">\n   _" + appended + "\n  </AppendedData>\n";
    xml += "</VTKFile>\n";
    return xml;
}

TEST(ImportVtkXml, EveryTypeAndEncoding) {
    TempDir dir;
    for (SampleType t : {SampleType::kUint8, SampleType::kInt8, SampleType::kUint16,
                         SampleType::kInt16, SampleType::kUint32, SampleType::kInt32,
                         SampleType::kFloat32, SampleType::kFloat64}) {
        SCOPED_TRACE(sampleTypeName(t));
        const Synthetic s = makeSynthetic({13, 11, 34}, t, uint32_t(t) + 80);
        VtiOptions o;
        for (const char* f : {"ascii", "binary", "appended"}) {
            SCOPED_TRACE(f);
            o.format = f;
            o.compressed = false;
            writeFile(dir.file("v.vti"), vtiFile(s, o));
            importAndCheck(dir.file("v.vti"), InputFormat::kAuto, s);
            if (o.format == "ascii") continue;
            o.compressed = true;
            writeFile(dir.file("v.vti"), vtiFile(s, o));
            importAndCheck(dir.file("v.vti"), InputFormat::kAuto, s);
        }
    }
    // UInt64 headers, big-endian data, appended base64, a block size that divides the data.
    const Synthetic s = makeSynthetic({20, 10, 33}, SampleType::kInt16, 4);
    for (bool compressed : {false, true})
        for (bool big : {false, true})
            for (bool b64 : {false, true}) {
                SCOPED_TRACE(std::string(compressed ? "zlib " : "") + (big ? "big " : "") +
                             (b64 ? "base64" : "raw"));
                VtiOptions o;
                o.compressed = compressed;
                o.big = big;
                o.header64 = true;
                o.appendedBase64 = b64;
                o.blockSize = 400;  // 20 x 10 x 33 x 2 bytes = 33 blocks exactly
                writeFile(dir.file("w.vti"), vtiFile(s, o));
                importAndCheck(dir.file("w.vti"), InputFormat::kAuto, s);
            }
    auto src = importVtkXml(dir.file("w.vti"));
    ASSERT_TRUE(src.ok()) << src.message();
    EXPECT_EQ(src->spacing, (std::array<double, 3>{0.5, 1.5, 2}));
    EXPECT_EQ(src->format, "vti");
    EXPECT_NE(src->describe().find("DataArray 'density'"), std::string::npos) << src->describe();
}

TEST(ImportVtkXml, ChoosesTheArray) {
    TempDir dir;
    const Synthetic s = makeSynthetic({9, 8, 7}, SampleType::kFloat32, 12);
    VtiOptions o;
    o.scalarsAttr = true;
    writeFile(dir.file("s.vti"), vtiFile(s, o));
    importAndCheck(dir.file("s.vti"), InputFormat::kVtkXml, s);
    // By name: the 3-component array is refused, an unknown name lists the arrays.
    auto v = importVolume(dir.file("s.vti"), InputFormat::kAuto, std::nullopt,
                          ImportOptions{"velocity"});
    ASSERT_FALSE(v.ok());
    EXPECT_NE(v.message().find("'velocity' has 3 components"), std::string::npos) << v.message();
    auto u = importVolume(dir.file("s.vti"), InputFormat::kAuto, std::nullopt, ImportOptions{"rho"});
    ASSERT_FALSE(u.ok());
    EXPECT_NE(u.message().find("no PointData array named 'rho' (--array); the arrays are "
                               "'velocity', 'density'"),
              std::string::npos)
        << u.message();
    auto d = importVolume(dir.file("s.vti"), InputFormat::kAuto, std::nullopt,
                          ImportOptions{"density"});
    ASSERT_TRUE(d.ok()) << d.message();
    EXPECT_EQ(d->dims, s.dims);
}

TEST(ImportVtkXml, BrokenFilesFailClearly) {
    TempDir dir;
    const Synthetic s = makeSynthetic({12, 10, 9}, SampleType::kUint16, 6);
    auto write = [&](const std::string& name, const VtiOptions& o) {
        writeFile(dir.file(name), vtiFile(s, o));
        return dir.file(name);
    };
    VtiOptions zb;
    zb.format = "binary";
    zb.compressed = true;
    zb.vectorFirst = false;
    // A bad base64 block: one character of the data replaced.
    {
        std::string f = vtiFile(s, zb);
        const size_t at = f.find("format=\"binary\">") + 200;
        f[at] = '*';
        writeFile(dir.file("b64.vti"), f);
        expectFailure(dir.file("b64.vti"), InputFormat::kAuto,
                      {"b64.vti", "bad base64 data", "character '*'", "at byte " + std::to_string(at)});
    }
    // Wrong compressed sizes: block 1 said to be shorter, then longer, than it is.
    VtiOptions za;
    za.compressed = true;
    za.vectorFirst = false;
    za.compSizeDelta = -3;
    expectFailure(write("short.vti", za), InputFormat::kAuto,
                  {"short.vti", "DataArray 'density', compressed block 1 of 3", "compressed size"});
    za.compSizeDelta = 3;
    expectFailure(write("long.vti", za), InputFormat::kAuto,
                  {"long.vti", "compressed block 1", "wrong compressed size"});
    // A block count of 2^31 in a file of a few blocks (found by fuzzing: the sizes were allocated
    // for the count before they were read, 16 GiB).
    {
        VtiOptions zc;
        zc.compressed = true;
        zc.vectorFirst = false;
        std::string f = vtiFile(s, zc);
        const size_t at = f.find("   _") + 4;
        f.replace(at, 4, std::string("\0\0\0\x80", 4));
        writeFile(dir.file("blocks.vti"), f);
        expectFailure(dir.file("blocks.vti"), InputFormat::kAuto,
                      {"blocks.vti", "DataArray 'density'"});
    }
    // Uncompressed, a byte count that is not the extent's.
    VtiOptions ua;
    ua.byteCountDelta = -2;
    expectFailure(write("count.vti", ua), InputFormat::kAuto,
                  {"count.vti", "DataArray 'density' holds 2158 bytes", "12 x 10 x 9", "2160"});
    // Appended data cut off.
    {
        std::string f = vtiFile(s, VtiOptions{});
        f.resize(f.size() - 500);
        writeFile(dir.file("cut.vti"), f);
        expectFailure(dir.file("cut.vti"), InputFormat::kAuto, {"cut.vti", "truncated"});
    }
    // Header-level refusals.
    auto edited = [&](const std::string& name, const std::string& from, const std::string& to) {
        std::string f = vtiFile(s, zb);
        const size_t at = f.find(from);
        EXPECT_NE(at, std::string::npos) << from;
        f.replace(at, from.size(), to);
        writeFile(dir.file(name), f);
        return dir.file(name);
    };
    expectFailure(edited("lz4.vti", "vtkZLibDataCompressor", "vtkLZ4DataCompressor"),
                  InputFormat::kAuto, {"lz4.vti", "'vtkLZ4DataCompressor' is not supported"});
    expectFailure(edited("grid.vti", "type=\"ImageData\"", "type=\"RectilinearGrid\""),
                  InputFormat::kAuto, {"grid.vti", "'RectilinearGrid'", "only ImageData"});
    expectFailure(edited("i64.vti", "type=\"UInt16\"", "type=\"Int64\""), InputFormat::kAuto,
                  {"i64.vti", "type 'Int64'"});
    expectFailure(edited("xml.vti", "</PointData>", "</PointDat>"), InputFormat::kAuto,
                  {"xml.vti", "not well-formed XML at line"});
    expectFailure(edited("ext.vti", "<Piece Extent=\"0 11", "<Piece Extent=\"1 11"),
                  InputFormat::kAuto, {"ext.vti", "is not the WholeExtent"});
}

}  // namespace
}  // namespace vmdsm::volume
