// `vmdsm brick` on the library-decoded formats (TIFF stacks, ...) end to end, as a user runs
// it: a good input bricks and reads back; bad input exits with status 1, prints one error line
// naming the file and the reason, and leaves nothing in the output directory. The files are
// written by small writers here (the library tests in tests/volume use the libraries' own).
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "testutil/files.h"
#include "testutil/programs.h"
#include "volume/bricked_volume.h"

namespace vmdsm::volume {
namespace {

using namespace vmdsm::testutil;  // TempDir, readFile, runVmdsm, ... (tests/testutil)
namespace fs = std::filesystem;

// A little-endian, uncompressed, one-strip-per-page uint8 TIFF with `pages` pages of X x Y;
// voxel (x, y, z) = (x + 2y + 5z + seed) mod 256.
std::string tiffBytes(uint32_t X, uint32_t Y, uint32_t pages, uint32_t seed = 0) {
    std::string b = std::string("II*\0", 4);
    auto u16 = [&](uint16_t v) { b.append(reinterpret_cast<const char*>(&v), 2); };
    auto u32 = [&](uint32_t v) { b.append(reinterpret_cast<const char*>(&v), 4); };
    u32(8);  // first IFD
    for (uint32_t z = 0; z < pages; ++z) {
        const uint32_t ifd = uint32_t(b.size());
        const uint32_t data = ifd + 2 + 9 * 12 + 4;
        u16(9);
        auto entry = [&](uint16_t tag, uint16_t type, uint32_t value) {
            u16(tag);
            u16(type);
            u32(1);
            if (type == 3) {
                u16(uint16_t(value));
                u16(0);
            } else {
                u32(value);
            }
        };
        entry(256, 4, X);          // ImageWidth
        entry(257, 4, Y);          // ImageLength
        entry(258, 3, 8);          // BitsPerSample
        entry(259, 3, 1);          // Compression: none
        entry(262, 3, 1);          // Photometric: min is black
        entry(273, 4, data);       // StripOffsets
        entry(277, 3, 1);          // SamplesPerPixel
        entry(278, 4, Y);          // RowsPerStrip
        entry(279, 4, X * Y);      // StripByteCounts
        u32(z + 1 < pages ? data + X * Y : 0);  // next IFD
        for (uint32_t y = 0; y < Y; ++y)
            for (uint32_t x = 0; x < X; ++x) b.push_back(char((x + 2 * y + 5 * z + seed) % 256));
    }
    return b;
}

TEST(BrickFormats, TiffStackAndDirectory) {
    TempDir dir;
    writeFile(dir.file("stack.tif"), tiffBytes(20, 12, 7));
    RunResult r = runVmdsm("brick " + dir.file("stack.tif") + " -o " + dir.file("s.vmdsm"));
    ASSERT_EQ(r.status, 0) << r.err;
    auto v = BrickedVolume::open(dir.file("s.vmdsm"));
    ASSERT_TRUE(v.ok()) << v.message();
    EXPECT_EQ(v->header().dims, (Dims3{20, 12, 7}));
    EXPECT_EQ(v->voxel(3, 4, 5), (3 + 8 + 25) % 256);
    EXPECT_EQ(v->header().provenance["format"], "tiff");

    fs::create_directories(dir.path() / "slices");
    for (uint32_t z = 0; z < 11; ++z)  // slice1 .. slice11: natural order, not byte order
        writeFile(dir.file("slices/slice" + std::to_string(z + 1) + ".tif"),
                  tiffBytes(9, 8, 1, 5 * z));
    r = runVmdsm("brick " + dir.file("slices") + " -o " + dir.file("d.vmdsm"));
    ASSERT_EQ(r.status, 0) << r.err;
    auto d = BrickedVolume::open(dir.file("d.vmdsm"));
    ASSERT_TRUE(d.ok()) << d.message();
    EXPECT_EQ(d->header().dims, (Dims3{9, 8, 11}));
    for (uint64_t z = 0; z < 11; ++z) EXPECT_EQ(d->voxel(1, 1, z), (1 + 2 + 5 * z) % 256) << z;
}

TEST(BrickFormats, BadTiffInputFailsClearlyAndLeavesNothing) {
    TempDir dir;
    fs::create_directories(dir.path() / "mixed");
    writeFile(dir.file("mixed/a1.tif"), tiffBytes(9, 8, 1));
    writeFile(dir.file("mixed/a2.tif"), tiffBytes(9, 7, 1));
    std::string cut = tiffBytes(16, 16, 3);
    cut.resize(cut.size() - 100);  // the last page's strip runs past the end
    writeFile(dir.file("cut.tif"), cut);
    writeFile(dir.file("fake.tif"), "II*\0 but nothing else");
    fs::create_directories(dir.path() / "out");
    const std::string o = " -o " + dir.file("out/x.vmdsm");
    struct Case {
        std::string args;
        std::vector<std::string> message;
    };
    const Case cases[] = {
        {"brick " + dir.file("mixed") + o, {"a2.tif", "9 x 7 uint8", "must match"}},
        {"brick " + dir.file("cut.tif") + o, {"cut.tif", "page 2", "corrupt or truncated strip 0"}},
        {"brick " + dir.file("fake.tif") + o, {"fake.tif", "not a readable TIFF"}},
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(c.args);
        const RunResult r = runVmdsm(c.args);
        EXPECT_EQ(r.status, 1);
        EXPECT_EQ(r.err.rfind("vmdsm brick: error: ", 0), 0u) << r.err;
        EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << "one line: " << r.err;
        for (const std::string& m : c.message) EXPECT_NE(r.err.find(m), std::string::npos) << r.err;
        EXPECT_TRUE(fs::is_empty(dir.path() / "out")) << "a failed run left something behind";
    }
}

// A 4 x 3 x 2 uint8 .nii with a qform: quaternion (b, c, d), qfac, pixdim 1 2 3, qoffset 10 20 30.
std::string niftiWithQform(float b, float c, float d, float qfac) {
    std::string h(352, '\0');
    auto put = [&](size_t off, auto v) { std::memcpy(h.data() + off, &v, sizeof v); };
    put(0, int32_t(348));
    put(40, int16_t(3));
    put(42, int16_t(4));
    put(44, int16_t(3));
    put(46, int16_t(2));
    put(70, int16_t(2));  // uint8
    put(72, int16_t(8));
    put(76, qfac);
    put(80, 1.0f);
    put(84, 2.0f);
    put(88, 3.0f);
    put(108, 352.0f);
    put(252, int16_t(1));  // qform_code: scanner anatomical
    put(256, b);
    put(260, c);
    put(264, d);
    put(268, 10.0f);
    put(272, 20.0f);
    put(276, 30.0f);
    std::memcpy(h.data() + 344, "n+1\0", 4);
    for (int v = 0; v < 24; ++v) h.push_back(char(v));
    return h;
}

// The orientation reaches the header and `vmdsm info`; a broken one exits 1 naming the field.
TEST(BrickFormats, NiftiOrientationInInfoAndBadQuaternion) {
    TempDir dir;
    // qfac −1, no rotation: RAS columns (1, 0, 0), (0, 2, 0), (0, 0, −3); LPS negates x and y.
    writeFile(dir.file("flip.nii"), niftiWithQform(0, 0, 0, -1));
    ASSERT_EQ(
        runVmdsm("brick " + dir.file("flip.nii") + " --quiet -o " + dir.file("f.vmdsm")).status, 0);
    const RunResult r = runVmdsm("info " + dir.file("f.vmdsm"));
    ASSERT_EQ(r.status, 0) << r.err;
    for (const char* s : {"to world     LPS, left-handed (flipped)", "M row 0    -1 0 0 -10",
                          "M row 1    0 -2 0 -20", "M row 2    0 0 -3 30", "M row 3    0 0 0 1"})
        EXPECT_NE(r.out.find(s), std::string::npos) << "missing '" << s << "' in\n" << r.out;

    fs::create_directories(dir.path() / "out");
    writeFile(dir.file("quat.nii"), niftiWithQform(0.8f, 0.8f, 0.1f, 1));
    const RunResult bad =
        runVmdsm("brick " + dir.file("quat.nii") + " -o " + dir.file("out/q.vmdsm"));
    EXPECT_EQ(bad.status, 1);
    for (const char* m : {"quat.nii", "qform", "quaternion out of range"})
        EXPECT_NE(bad.err.find(m), std::string::npos) << bad.err;
    EXPECT_TRUE(fs::is_empty(dir.path() / "out"));
}

// A .vti of 4 x 3 x 2 with a 3-component array first and two scalar arrays, inline ascii or
// `binary` (base64 of a UInt32 header and the uint8 data, as given).
std::string vti(const std::string& densityFormat, const std::string& densityText) {
    std::string ones;
    for (int i = 0; i < 72; ++i) ones += "1 ";
    return "<?xml version=\"1.0\"?>\n<VTKFile type=\"ImageData\" version=\"1.0\" "
           "byte_order=\"LittleEndian\" header_type=\"UInt32\">\n"
           "<ImageData WholeExtent=\"0 3 0 2 0 1\" Origin=\"0 0 0\" Spacing=\"1 2 3\">\n"
           "<Piece Extent=\"0 3 0 2 0 1\"><PointData>\n"
           "<DataArray type=\"Float32\" Name=\"v\" NumberOfComponents=\"3\" format=\"ascii\">" + ones +
           "</DataArray>\n<DataArray type=\"UInt8\" Name=\"density\" format=\"" + densityFormat +
           "\">" + densityText + "</DataArray>\n"
           "<DataArray type=\"Int16\" Name=\"other\" format=\"ascii\">"
           "-1 -2 -3 -4 -5 -6 -7 -8 -9 -10 -11 -12 -13 -14 -15 -16 -17 -18 -19 -20 -21 -22 -23 -24"
           "</DataArray>\n</PointData></Piece></ImageData></VTKFile>\n";
}

// A NIfTI "head" of N³ uint8 voxels at 2 mm whose sform maps voxel (i, j, k) to the RAS point
// ras(i, j, k): a ball with a nose (anterior, +y) and an ear (the patient's left, −x), sampled
// at each voxel's RAS position, so every storage order describes one object in the world.
template <typename Ras>
std::string niftiHead(const float (&srow)[3][4], Ras ras) {
    constexpr int N = 24;
    std::string h(352, '\0');
    auto put = [&](size_t off, auto v) { std::memcpy(h.data() + off, &v, sizeof v); };
    put(0, int32_t(348));
    for (int a = 0; a < 4; ++a) put(40 + 2 * a, int16_t(a == 0 ? 3 : N));
    put(70, int16_t(2));  // uint8
    put(72, int16_t(8));
    for (int a = 0; a < 4; ++a) put(76 + 4 * a, a == 0 ? 1.0f : 2.0f);
    put(108, 352.0f);
    put(254, int16_t(1));  // sform_code: scanner anatomical
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) put(280 + 16 * r + 4 * c, srow[r][c]);
    std::memcpy(h.data() + 344, "n+1\0", 4);
    auto blob = [](double x, double y, double z, double r) {
        return std::max(0.0, 1 - std::sqrt(x * x + y * y + z * z) / r);
    };
    for (int k = 0; k < N; ++k)
        for (int j = 0; j < N; ++j)
            for (int i = 0; i < N; ++i) {
                const auto [x, y, z] = ras(double(i), double(j), double(k));
                const double v = std::max({blob(x, y, z, 14), blob(x, y - 14, z - 2, 5),
                                           blob(x + 14, y, z, 4)});
                h.push_back(char(uint8_t(250 * v)));
            }
    return h;
}

// The same head stored in three voxel orders (RAS-ordered, i and j reversed, the axes permuted)
// renders to the same image with the default camera: the renderer places voxels by the
// transform, not by their order in the file, as 3D Slicer does.
TEST(BrickFormats, AHeadInAnyVoxelOrderRendersTheSame) {
    TempDir dir;
    static constexpr double o = 23;
    struct Order {
        const char* name;
        float srow[3][4];
        std::array<double, 3> (*ras)(double, double, double);
    } orders[] = {
        {"ras", {{2, 0, 0, -23}, {0, 2, 0, -23}, {0, 0, 2, -23}},
         [](double i, double j, double k) { return std::array{2 * i - o, 2 * j - o, 2 * k - o}; }},
        {"lps", {{-2, 0, 0, 23}, {0, -2, 0, 23}, {0, 0, 2, -23}},
         [](double i, double j, double k) { return std::array{o - 2 * i, o - 2 * j, 2 * k - o}; }},
        {"permuted", {{0, 2, 0, -23}, {0, 0, 2, -23}, {2, 0, 0, -23}},
         [](double i, double j, double k) { return std::array{2 * j - o, 2 * k - o, 2 * i - o}; }},
    };
    std::string first;
    for (const Order& ord : orders) {
        SCOPED_TRACE(ord.name);
        const std::string nii = dir.file(std::string(ord.name) + ".nii");
        const std::string vol = dir.file(std::string(ord.name) + ".vmdsm");
        const std::string png = dir.file(std::string(ord.name) + ".png");
        writeFile(nii, niftiHead(ord.srow, ord.ras));
        const RunResult b = runVmdsm("brick " + nii + " --quiet -o " + vol);
        ASSERT_EQ(b.status, 0) << b.err;
        const RunResult r = runVmdsm("render " + vol + " -o " + png +
                                     " --width 96 --height 96 --isovalue 100 --threads 2");
        ASSERT_EQ(r.status, 0) << r.err;
        const std::string image = readFile(png);
        ASSERT_GT(image.size(), 100u);
        if (first.empty()) first = image;
        else EXPECT_TRUE(image == first) << ord.name << " renders another image than ras";
    }
}

TEST(BrickFormats, VtkXmlArraysAndBadBase64) {
    TempDir dir;
    std::string values;
    for (int i = 0; i < 24; ++i) values += std::to_string(10 * i) + " ";
    writeFile(dir.file("a.vti"), vti("ascii", values));
    RunResult r = runVmdsm("brick " + dir.file("a.vti") + " -o " + dir.file("a.vmdsm"));
    ASSERT_EQ(r.status, 0) << r.err;
    auto v = BrickedVolume::open(dir.file("a.vmdsm"));
    ASSERT_TRUE(v.ok()) << v.message();
    EXPECT_EQ(v->header().dims, (Dims3{4, 3, 2}));
    EXPECT_EQ(v->voxel(1, 2, 1), 10 * (1 + 4 * (2 + 3 * 1)));
    EXPECT_EQ(v->header().spacing, (std::array<double, 3>{1, 2, 3}));
    r = runVmdsm("brick " + dir.file("a.vti") + " --array other -o " + dir.file("o.vmdsm"));
    ASSERT_EQ(r.status, 0) << r.err;
    auto o = BrickedVolume::open(dir.file("o.vmdsm"));
    ASSERT_TRUE(o.ok()) << o.message();
    EXPECT_EQ(o->voxel(3, 0, 0), -4);

    // base64 of the header (24) and 24 bytes, with one character made invalid.
    writeFile(dir.file("bad.vti"), vti("binary", "GAAAAAABAgMEBQYHCAkKCwwN#g8QERITFBUWFw=="));
    fs::create_directories(dir.path() / "out");
    r = runVmdsm("brick " + dir.file("bad.vti") + " -o " + dir.file("out/x.vmdsm"));
    EXPECT_EQ(r.status, 1);
    EXPECT_EQ(r.err.rfind("vmdsm brick: error: ", 0), 0u) << r.err;
    EXPECT_NE(r.err.find("bad.vti: bad base64 data: character '#'"), std::string::npos) << r.err;
    EXPECT_TRUE(fs::is_empty(dir.path() / "out")) << "a failed run left something behind";
    r = runVmdsm("brick " + dir.file("a.vti") + " --array nope -o " + dir.file("out/x.vmdsm"));
    EXPECT_EQ(r.status, 1);
    EXPECT_NE(r.err.find("no PointData array named 'nope'"), std::string::npos) << r.err;
    EXPECT_TRUE(fs::is_empty(dir.path() / "out"));
}

}  // namespace
}  // namespace vmdsm::volume
