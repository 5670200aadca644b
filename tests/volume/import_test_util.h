// Helpers for the importer and bricker tests: gzip/zlib, writers of small synthetic files in every
// supported format, the round-trip check (every voxel of a bricked output, padding included,
// equals the input voxel it came from) and the statistics of a real dataset. The temporary
// directories, file I/O, dataset paths and SHA-256 they use are the shared ones of tests/testutil.
#pragma once

// GCC 12 reports false -Wrestrict errors inside std::string's operator+ chains (GCC bug 105651).
#if defined(__GNUC__) && !defined(__clang__) && __GNUC__ == 12
#pragma GCC diagnostic ignored "-Wrestrict"
#endif

#include <gtest/gtest.h>
#include <unistd.h>
#include <zlib.h>

#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "testutil/datasets.h"
#include "testutil/files.h"
#include "testutil/sha256.h"
#include "volume/bricked_volume.h"
#include "volume/bricker.h"
#include "volume/importers/importers.h"
#include "volume/macrocell_grid.h"

namespace vmdsm::volume::testutil {

namespace fs = std::filesystem;

using vmdsm::testutil::readFile;
using vmdsm::testutil::TempDir;
using vmdsm::testutil::writeFile;

// gzip (windowBits 31) or zlib (15) stream of `in`.
inline std::string deflateBytes(const std::string& in, bool gzip = true, int level = 6) {
    z_stream zs{};
    deflateInit2(&zs, level, Z_DEFLATED, gzip ? 31 : 15, 8, Z_DEFAULT_STRATEGY);
    std::string out(deflateBound(&zs, uLong(in.size())) + 64, '\0');
    zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(in.data()));
    zs.avail_in = uInt(in.size());
    zs.next_out = reinterpret_cast<Bytef*>(out.data());
    zs.avail_out = uInt(out.size());
    deflate(&zs, Z_FINISH);
    out.resize(zs.total_out);
    deflateEnd(&zs);
    return out;
}
inline std::string gzipBytes(const std::string& in) { return deflateBytes(in, true); }

// A synthetic volume: values per sample type, as doubles (exactly representable in the type).
struct Synthetic {
    Dims3 dims{};
    SampleType type = SampleType::kUint8;
    std::vector<double> v;  // x fastest
    double at(uint64_t x, uint64_t y, uint64_t z) const {
        return v[x + dims[0] * (y + dims[1] * z)];
    }
};

inline Synthetic makeSynthetic(Dims3 dims, SampleType t, uint32_t seed = 1) {
    Synthetic s;
    s.dims = dims;
    s.type = t;
    s.v.resize(dims[0] * dims[1] * dims[2]);
    std::mt19937 rng(seed);
    for (size_t i = 0; i < s.v.size(); ++i) {
        const uint32_t r = rng();
        switch (t) {
            case SampleType::kUint8: s.v[i] = r % 256; break;
            case SampleType::kInt8: s.v[i] = int(r % 256) - 128; break;
            case SampleType::kUint16: s.v[i] = r % 65536; break;
            case SampleType::kInt16: s.v[i] = int(r % 65536) - 32768; break;
            case SampleType::kUint32: s.v[i] = r % (1u << 24); break;  // exact in float32
            case SampleType::kInt32: s.v[i] = int(r % (1u << 25)) - (1 << 24); break;
            case SampleType::kFloat32: s.v[i] = double(float(int(r % 20001) - 10000) / 64.0f); break;
            case SampleType::kFloat64: s.v[i] = double(float((int(r % 20001) - 10000) / 128.0)); break;
        }
    }
    return s;
}

template <typename T>
void appendSample(std::string& out, T v, bool big) {
    unsigned char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    const bool hostLittle = std::endian::native == std::endian::little;
    if (big == hostLittle) std::reverse(b, b + sizeof(T));
    out.append(reinterpret_cast<const char*>(b), sizeof(T));
}

// The voxels as file bytes in the given byte order.
inline std::string sampleBytes(const Synthetic& s, ByteOrder order) {
    std::string out;
    out.reserve(s.v.size() * sampleSize(s.type));
    const bool big = order == ByteOrder::kBig;
    for (double d : s.v) {
        switch (s.type) {
            case SampleType::kUint8: appendSample(out, uint8_t(d), big); break;
            case SampleType::kInt8: appendSample(out, int8_t(d), big); break;
            case SampleType::kUint16: appendSample(out, uint16_t(d), big); break;
            case SampleType::kInt16: appendSample(out, int16_t(d), big); break;
            case SampleType::kUint32: appendSample(out, uint32_t(d), big); break;
            case SampleType::kInt32: appendSample(out, int32_t(d), big); break;
            case SampleType::kFloat32: appendSample(out, float(d), big); break;
            case SampleType::kFloat64: appendSample(out, double(d), big); break;
        }
    }
    return out;
}

inline std::string asciiValues(const Synthetic& s) {
    std::string out;
    char buf[64];
    for (size_t i = 0; i < s.v.size(); ++i) {
        std::snprintf(buf, sizeof buf, isFloatSample(s.type) ? "%.17g" : "%.0f", s.v[i]);
        out += buf;
        out += (i % 9 == 8) ? '\n' : ' ';
    }
    return out;
}

// ---- Format writers -------------------------------------------------------------------------

inline const char* nrrdTypeName(SampleType t) {
    switch (t) {
        case SampleType::kUint8: return "uchar";
        case SampleType::kInt8: return "signed char";
        case SampleType::kUint16: return "unsigned short";
        case SampleType::kInt16: return "short";
        case SampleType::kUint32: return "uint";
        case SampleType::kInt32: return "int";
        case SampleType::kFloat32: return "float";
        case SampleType::kFloat64: return "double";
    }
    return "";
}

inline std::string nrrdHeader(const Synthetic& s, const std::string& encoding, ByteOrder order,
                              const std::string& extra = "") {
    std::string h = "NRRD0004\n# written by the vmdsm tests\n";
    h += "type: " + std::string(nrrdTypeName(s.type)) + "\n";
    h += "dimension: 3\n";
    h += "sizes: " + std::to_string(s.dims[0]) + " " + std::to_string(s.dims[1]) + " " +
         std::to_string(s.dims[2]) + "\n";
    h += "encoding: " + encoding + "\n";
    if (sampleSize(s.type) > 1)
        h += std::string("endian: ") + (order == ByteOrder::kBig ? "big" : "little") + "\n";
    h += "spacings: 0.5 0.75 2\n";
    h += extra;
    return h;
}

inline const char* metaTypeName(SampleType t) {
    switch (t) {
        case SampleType::kUint8: return "MET_UCHAR";
        case SampleType::kInt8: return "MET_CHAR";
        case SampleType::kUint16: return "MET_USHORT";
        case SampleType::kInt16: return "MET_SHORT";
        case SampleType::kUint32: return "MET_UINT";
        case SampleType::kInt32: return "MET_INT";
        case SampleType::kFloat32: return "MET_FLOAT";
        case SampleType::kFloat64: return "MET_DOUBLE";
    }
    return "";
}

inline std::string mhdHeader(const Synthetic& s, ByteOrder order, bool compressed,
                             const std::string& dataFile, const std::string& extra = "") {
    std::string h = "ObjectType = Image\nNDims = 3\n";
    h += "DimSize = " + std::to_string(s.dims[0]) + " " + std::to_string(s.dims[1]) + " " +
         std::to_string(s.dims[2]) + "\n";
    h += "ElementSpacing = 1.5 1.25 3\n";
    h += std::string("BinaryData = True\nBinaryDataByteOrderMSB = ") +
         (order == ByteOrder::kBig ? "True" : "False") + "\n";
    h += std::string("CompressedData = ") + (compressed ? "True" : "False") + "\n";
    h += extra;
    h += std::string("ElementType = ") + metaTypeName(s.type) + "\n";
    h += "ElementDataFile = " + dataFile + "\n";
    return h;
}

inline int niftiDatatype(SampleType t) {
    switch (t) {
        case SampleType::kUint8: return 2;
        case SampleType::kInt16: return 4;
        case SampleType::kInt32: return 8;
        case SampleType::kFloat32: return 16;
        case SampleType::kFloat64: return 64;
        case SampleType::kInt8: return 256;
        case SampleType::kUint16: return 512;
        case SampleType::kUint32: return 768;
    }
    return 0;
}

struct NiftiOptions {
    ByteOrder order = ByteOrder::kLittle;
    float voxOffset = 352;
    float slope = 1, inter = 0;
    int datatype = -1;  // -1: from the sample type
    int bitpix = -1;
    int dim4 = 1;
    bool pair = false;  // magic ni1
    int sizeofHdr = 348;
    std::array<float, 3> pixdim{0.8f, 0.9f, 2.5f};
    float qfac = 1;  // pixdim[0]
    int qformCode = 0, sformCode = 0;
    std::array<float, 3> quatern{0, 0, 0};  // b, c, d
    std::array<float, 3> qoffset{0, 0, 0};
    std::array<float, 12> srow{};  // srow_x, srow_y, srow_z
};

inline std::string niftiHeader(const Synthetic& s, const NiftiOptions& o) {
    std::string h(size_t(o.pair ? 348 : o.voxOffset), '\0');
    const bool big = o.order == ByteOrder::kBig;
    auto put = [&](size_t off, auto v) {
        std::string b;
        appendSample(b, v, big);
        std::memcpy(h.data() + off, b.data(), b.size());
    };
    put(0, int32_t(o.sizeofHdr));
    put(40, int16_t(o.dim4 > 1 ? 4 : 3));
    put(42, int16_t(s.dims[0]));
    put(44, int16_t(s.dims[1]));
    put(46, int16_t(s.dims[2]));
    put(48, int16_t(o.dim4));
    for (int i = 5; i <= 7; ++i) put(size_t(40 + 2 * i), int16_t(1));
    put(70, int16_t(o.datatype >= 0 ? o.datatype : niftiDatatype(s.type)));
    put(72, int16_t(o.bitpix >= 0 ? o.bitpix : int(8 * sampleSize(s.type))));
    put(76, o.qfac);
    put(80, o.pixdim[0]);
    put(84, o.pixdim[1]);
    put(88, o.pixdim[2]);
    put(252, int16_t(o.qformCode));
    put(254, int16_t(o.sformCode));
    for (int i = 0; i < 3; ++i) put(size_t(256 + 4 * i), o.quatern[size_t(i)]);
    for (int i = 0; i < 3; ++i) put(size_t(268 + 4 * i), o.qoffset[size_t(i)]);
    for (int i = 0; i < 12; ++i) put(size_t(280 + 4 * i), o.srow[size_t(i)]);
    put(108, o.pair ? 0.0f : o.voxOffset);
    put(112, o.slope);
    put(116, o.inter);
    std::memcpy(h.data() + 344, o.pair ? "ni1\0" : "n+1\0", 4);
    return h;
}

struct MrcOptions {
    ByteOrder order = ByteOrder::kLittle;
    int mode = -1;  // -1: from the sample type
    int nsymbt = 0;
    std::array<int, 3> map{1, 2, 3};
    bool stamp = true;
};

inline int mrcMode(SampleType t) {
    switch (t) {
        case SampleType::kInt8: return 0;
        case SampleType::kInt16: return 1;
        case SampleType::kFloat32: return 2;
        case SampleType::kUint16: return 6;
        default: return -1;
    }
}

inline std::string mrcHeader(const Synthetic& s, const MrcOptions& o) {
    std::string h(1024, '\0');
    const bool big = o.order == ByteOrder::kBig;
    auto put = [&](int word, auto v) {
        std::string b;
        appendSample(b, v, big);
        std::memcpy(h.data() + 4 * word, b.data(), 4);
    };
    put(0, int32_t(s.dims[0]));
    put(1, int32_t(s.dims[1]));
    put(2, int32_t(s.dims[2]));
    put(3, int32_t(o.mode >= 0 ? o.mode : mrcMode(s.type)));
    put(7, int32_t(s.dims[0]));
    put(8, int32_t(s.dims[1]));
    put(9, int32_t(s.dims[2]));
    put(10, float(s.dims[0]) * 2.0f);  // spacing 2, 3, 4
    put(11, float(s.dims[1]) * 3.0f);
    put(12, float(s.dims[2]) * 4.0f);
    put(13, 90.0f);
    put(14, 90.0f);
    put(15, 90.0f);
    put(16, int32_t(o.map[0]));
    put(17, int32_t(o.map[1]));
    put(18, int32_t(o.map[2]));
    put(23, int32_t(o.nsymbt));
    std::memcpy(h.data() + 208, "MAP ", 4);
    if (o.stamp) {
        if (big) {
            h[212] = 0x11;
            h[213] = 0x11;
        } else {
            h[212] = 0x44;
            h[213] = 0x44;
        }
    }
    h += std::string(size_t(o.nsymbt), 'E');
    return h;
}

inline const char* vtkTypeName(SampleType t) {
    switch (t) {
        case SampleType::kUint8: return "unsigned_char";
        case SampleType::kInt8: return "char";
        case SampleType::kUint16: return "unsigned_short";
        case SampleType::kInt16: return "short";
        case SampleType::kUint32: return "unsigned_int";
        case SampleType::kInt32: return "int";
        case SampleType::kFloat32: return "float";
        case SampleType::kFloat64: return "double";
    }
    return "";
}

inline std::string vtkHeader(const Synthetic& s, bool binary) {
    const uint64_t n = s.dims[0] * s.dims[1] * s.dims[2];
    return "# vtk DataFile Version 3.0\nsynthetic test volume\n" +
           std::string(binary ? "BINARY" : "ASCII") + "\nDATASET STRUCTURED_POINTS\nDIMENSIONS " +
           std::to_string(s.dims[0]) + " " + std::to_string(s.dims[1]) + " " +
           std::to_string(s.dims[2]) + "\nSPACING 1 2 3\nORIGIN 0 0 0\nPOINT_DATA " +
           std::to_string(n) + "\nSCALARS density " + vtkTypeName(s.type) +
           " 1\nLOOKUP_TABLE default\n";
}

// ---- Bricking and checks --------------------------------------------------------------------

inline BrickerOptions quietOptions(unsigned threads = 2) {
    BrickerOptions o;
    o.threads = threads;
    return o;
}

// Imports with `f`, bricks into dir/out.vmdsm, and returns the output path ("" on failure, with a
// gtest failure recorded).
inline Result<BrickReport> brickTo(const ImportSource& src, const std::string& out,
                                   const BrickerOptions& o = quietOptions()) {
    return brickVolume(src, out, o);
}

// Every voxel of the output, the padding included (clamp-to-edge), equals the input; the stored
// macrocells equal a brute-force build from the written data.
inline void expectRoundTrip(const std::string& out, const Synthetic& s) {
    auto vol = BrickedVolume::open(out);
    ASSERT_TRUE(vol.ok()) << vol.message();
    ASSERT_EQ(vol->header().dims, s.dims);
    ASSERT_EQ(vol->header().voxelType, storedType(s.type));
    const Dims3 p = vol->layout().paddedDims();
    uint64_t bad = 0;
    for (uint64_t z = 0; z < p[2]; ++z)
        for (uint64_t y = 0; y < p[1]; ++y)
            for (uint64_t x = 0; x < p[0]; ++x) {
                const double want = s.at(std::min(x, s.dims[0] - 1), std::min(y, s.dims[1] - 1),
                                         std::min(z, s.dims[2] - 1));
                const double got = vol->voxel(x, y, z);
                if (got != want && bad++ < 5)
                    ADD_FAILURE() << out << ": voxel (" << x << "," << y << "," << z << ") = " << got
                                  << ", expected " << want;
            }
    ASSERT_EQ(bad, 0u);
    auto brute = MacrocellGrid::buildFrom(s.dims, vol->header().macrocell,
                                          [&](uint64_t x, uint64_t y, uint64_t z) {
                                              return float(s.at(x, y, z));
                                          });
    const auto& g = vol->macrocells();
    ASSERT_EQ(g.numLevels(), brute.numLevels());
    for (int l = 0; l < g.numLevels(); ++l) {
        ASSERT_EQ(g.level(l).size(), brute.level(l).size());
        for (size_t i = 0; i < g.level(l).size(); ++i) {
            ASSERT_EQ(g.level(l)[i].min, brute.level(l)[i].min) << "level " << l << " cell " << i;
            ASSERT_EQ(g.level(l)[i].max, brute.level(l)[i].max) << "level " << l << " cell " << i;
        }
    }
    double lo = INFINITY, hi = -INFINITY;
    for (double d : s.v) {
        lo = std::min(lo, double(float(d)));
        hi = std::max(hi, double(float(d)));
    }
    EXPECT_EQ(vol->header().valueMin, lo);
    EXPECT_EQ(vol->header().valueMax, hi);
}

// Every entry of `t` (rows x, y, z of world; columns i, j, k, offset) within `tol` of `want`.
inline void expectTransform(const WorldTransform& t, const std::array<std::array<double, 4>, 3>& want,
                            double tol = 1e-6) {
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c)
            EXPECT_NEAR(t.m[size_t(r)][size_t(c)], want[size_t(r)][size_t(c)], tol)
                << "entry [" << r << "][" << c << "]";
}

// Imports `path` with `f` and checks the round trip against `s`.
inline void importAndCheck(const std::string& path, InputFormat f, const Synthetic& s,
                           const std::optional<RawParams>& raw = std::nullopt,
                           const BrickerOptions& o = quietOptions()) {
    auto src = importVolume(path, f, raw);
    ASSERT_TRUE(src.ok()) << src.message();
    EXPECT_EQ(src->dims, s.dims);
    EXPECT_EQ(src->sampleType, s.type);
    const std::string out = path + ".vmdsm";
    auto r = brickVolume(*src, out, o);
    ASSERT_TRUE(r.ok()) << r.message();
    expectRoundTrip(out, s);
    std::filesystem::remove(out);
}

// Expects the import (or, if the import succeeds, the bricking) to fail with a message that
// contains every one of `needles`, and no output file or temporary left in `dir`.
inline void expectFailure(const std::string& path, InputFormat f,
                          const std::vector<std::string>& needles,
                          const std::optional<RawParams>& raw = std::nullopt) {
    const std::string out = path + ".vmdsm";
    auto src = importVolume(path, f, raw);
    std::string msg;
    if (!src.ok()) {
        msg = src.message();
    } else {
        auto r = brickVolume(*src, out, quietOptions());
        ASSERT_FALSE(r.ok()) << path << ": bricking succeeded but should have failed";
        msg = r.message();
    }
    for (const std::string& n : needles)
        EXPECT_NE(msg.find(n), std::string::npos) << "message '" << msg << "' lacks '" << n << "'";
    EXPECT_FALSE(std::filesystem::exists(out)) << out << " left behind";
    const fs::path dir = fs::path(path).parent_path();
    for (auto& e : fs::directory_iterator(dir))
        EXPECT_EQ(e.path().string().find(".tmp-"), std::string::npos)
            << "temporary " << e.path() << " left behind";
}

// ---- Real datasets (testutil/datasets.h) ------------------------------------------------

using vmdsm::testutil::datasetPath;
using vmdsm::testutil::datasetsDir;
using vmdsm::testutil::Sha256;

struct VolumeStats {
    double min = INFINITY, max = -INFINITY, mean = 0, nonZeroFraction = 0;
    std::string sha256;  // of the voxels in file order (x fastest), stored type, little-endian
};

// Statistics of the real (unpadded) voxels of a bricked dataset, read back through the tables.
inline VolumeStats statsOf(const BrickedVolume& vol) {
    VolumeStats st;
    const Dims3 d = vol.header().dims;
    const size_t vb = vol.layout().voxelBytes();
    const uint8_t* data = vol.data();
    Sha256 sha;
    double sum = 0;
    uint64_t nonZero = 0;
    std::vector<uint8_t> row(d[0] * vb);
    for (uint64_t z = 0; z < d[2]; ++z)
        for (uint64_t y = 0; y < d[1]; ++y) {
            for (uint64_t x = 0; x < d[0]; ++x) {
                const uint64_t i = vol.layout().index(x, y, z);
                std::memcpy(row.data() + x * vb, data + i * vb, vb);
                const double v = vol.voxel(x, y, z);
                st.min = std::min(st.min, v);
                st.max = std::max(st.max, v);
                sum += v;
                nonZero += v != 0;
            }
            sha.update(row.data(), row.size());
        }
    const double n = double(d[0] * d[1] * d[2]);
    st.mean = sum / n;
    st.nonZeroFraction = double(nonZero) / n;
    st.sha256 = sha.hex();
    return st;
}

}  // namespace vmdsm::volume::testutil
