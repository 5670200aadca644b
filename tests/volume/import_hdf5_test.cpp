// HDF5 importer: datasets written by the HDF5 library itself from a known volume (every sample
// type, contiguous and chunked, gzip + shuffle, chunks that do not divide the dims, big-endian
// file types), named as file.h5:/group/dataset, with --array, or found as the only 3-D
// dataset; checked voxel for voxel through the bricker. Bad input: a path that does not exist
// (group or dataset), a group, a 2-D dataset, a compound type, a file that is not HDF5, several
// 3-D datasets and no name, and a corrupt compressed chunk; each refused naming the file and the
// reason with nothing left behind.
#include <gtest/gtest.h>
#include <hdf5.h>

#include "import_test_util.h"

namespace vmdsm::volume {
namespace {

using namespace testutil;

hid_t memType(SampleType t) {
    switch (t) {
        case SampleType::kUint8: return H5T_NATIVE_UINT8;
        case SampleType::kInt8: return H5T_NATIVE_INT8;
        case SampleType::kUint16: return H5T_NATIVE_UINT16;
        case SampleType::kInt16: return H5T_NATIVE_INT16;
        case SampleType::kUint32: return H5T_NATIVE_UINT32;
        case SampleType::kInt32: return H5T_NATIVE_INT32;
        case SampleType::kFloat32: return H5T_NATIVE_FLOAT;
        case SampleType::kFloat64: return H5T_NATIVE_DOUBLE;
    }
    return H5T_NATIVE_UINT8;
}

hid_t bigEndianType(SampleType t) {
    switch (t) {
        case SampleType::kUint8: return H5T_STD_U8BE;
        case SampleType::kInt8: return H5T_STD_I8BE;
        case SampleType::kUint16: return H5T_STD_U16BE;
        case SampleType::kInt16: return H5T_STD_I16BE;
        case SampleType::kUint32: return H5T_STD_U32BE;
        case SampleType::kInt32: return H5T_STD_I32BE;
        case SampleType::kFloat32: return H5T_IEEE_F32BE;
        case SampleType::kFloat64: return H5T_IEEE_F64BE;
    }
    return H5T_STD_U8BE;
}

struct H5Options {
    std::array<hsize_t, 3> chunk{0, 0, 0};  // z, y, x; 0: contiguous
    bool gzip = false;
    bool bigEndian = false;
};

// Writes `s` as dataset `name` (groups created) of `file`, which is created if `create`.
void writeDataset(const std::string& file, const std::string& name, const Synthetic& s,
                  const H5Options& o = {}, bool create = true) {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    const hid_t f = create ? H5Fcreate(file.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT)
                           : H5Fopen(file.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    ASSERT_GE(f, 0) << file;
    const hsize_t dims[3] = {s.dims[2], s.dims[1], s.dims[0]};
    const hid_t space = H5Screate_simple(3, dims, nullptr);
    const hid_t lcpl = H5Pcreate(H5P_LINK_CREATE);
    H5Pset_create_intermediate_group(lcpl, 1);
    const hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
    if (o.chunk[0]) {
        H5Pset_chunk(dcpl, 3, o.chunk.data());
        if (o.gzip) {
            H5Pset_shuffle(dcpl);
            H5Pset_deflate(dcpl, 6);
        }
    }
    const hid_t ftype = o.bigEndian ? bigEndianType(s.type) : memType(s.type);
    const hid_t d = H5Dcreate2(f, name.c_str(), ftype, space, lcpl, dcpl, H5P_DEFAULT);
    ASSERT_GE(d, 0) << name;
    const std::string bytes = sampleBytes(s, std::endian::native == std::endian::little
                                                 ? ByteOrder::kLittle
                                                 : ByteOrder::kBig);
    ASSERT_GE(H5Dwrite(d, memType(s.type), H5S_ALL, H5S_ALL, H5P_DEFAULT, bytes.data()), 0);
    H5Dclose(d);
    H5Pclose(dcpl);
    H5Pclose(lcpl);
    H5Sclose(space);
    H5Fclose(f);
}

TEST(ImportHdf5, EveryTypeContiguousAndChunked) {
    TempDir dir;
    for (SampleType t : {SampleType::kUint8, SampleType::kInt8, SampleType::kUint16,
                         SampleType::kInt16, SampleType::kUint32, SampleType::kInt32,
                         SampleType::kFloat32, SampleType::kFloat64}) {
        SCOPED_TRACE(sampleTypeName(t));
        const Synthetic s = makeSynthetic({19, 13, 37}, t, uint32_t(t) + 90);
        writeDataset(dir.file("c.h5"), "/volume", s);
        importAndCheck(dir.file("c.h5"), InputFormat::kAuto, s);  // the only 3-D dataset
        H5Options o;
        o.chunk = {5, 6, 7};  // does not divide 37 x 13 x 19
        o.gzip = true;
        o.bigEndian = t != SampleType::kUint8;
        writeDataset(dir.file("z.h5"), "/sim/step0/density", s, o);
        auto src = importVolume(dir.file("z.h5") + ":/sim/step0/density", InputFormat::kAuto,
                                std::nullopt);
        ASSERT_TRUE(src.ok()) << src.message();
        auto r = brickVolume(*src, dir.file("z.vmdsm"), quietOptions());
        ASSERT_TRUE(r.ok()) << r.message();
        expectRoundTrip(dir.file("z.vmdsm"), s);
    }
    // Chunks deeper than the bricker's slab, and a 2-D dataset beside the volume.
    const Synthetic s = makeSynthetic({40, 30, 70}, SampleType::kFloat32, 3);
    H5Options deep;
    deep.chunk = {64, 8, 8};
    deep.gzip = true;
    writeDataset(dir.file("deep.h5"), "/a/v", s, deep);
    writeDataset(dir.file("deep.h5"), "/a/mask", makeSynthetic({40, 30, 1}, SampleType::kUint8), {},
                 false);
    auto src = importVolume(dir.file("deep.h5"), InputFormat::kHdf5, std::nullopt,
                            ImportOptions{"/a/v"});
    ASSERT_TRUE(src.ok()) << src.message();
    EXPECT_EQ(src->format, "hdf5");
    EXPECT_NE(src->describe().find("chunked 8x8x64, shuffle, gzip"), std::string::npos)
        << src->describe();
    auto r = brickVolume(*src, dir.file("deep.vmdsm"), quietOptions());
    ASSERT_TRUE(r.ok()) << r.message();
    expectRoundTrip(dir.file("deep.vmdsm"), s);
    EXPECT_GT(r->inputBytes, 0u);
}

// As testutil::expectFailure, for inputs named file.h5:/dataset (the output goes to `dir`).
void expectH5Failure(const TempDir& dir, const std::string& input,
                     const std::vector<std::string>& needles) {
    SCOPED_TRACE(input);
    const std::string out = dir.file("out.vmdsm");
    auto src = importVolume(input, InputFormat::kAuto, std::nullopt);
    std::string msg;
    if (!src.ok()) {
        msg = src.message();
    } else {
        auto r = brickVolume(*src, out, quietOptions());
        ASSERT_FALSE(r.ok()) << input << ": bricking succeeded but should have failed";
        msg = r.message();
    }
    for (const std::string& n : needles)
        EXPECT_NE(msg.find(n), std::string::npos) << "message '" << msg << "' lacks '" << n << "'";
    for (auto& e : fs::directory_iterator(dir.path())) {
        EXPECT_NE(e.path().filename(), "out.vmdsm") << "output left behind";
        EXPECT_EQ(e.path().string().find(".tmp-"), std::string::npos)
            << "temporary " << e.path() << " left behind";
    }
}

TEST(ImportHdf5, BadInputFailsClearly) {
    TempDir dir;
    const Synthetic s = makeSynthetic({10, 9, 8}, SampleType::kInt16, 7);
    H5Options o;
    o.chunk = {4, 4, 4};
    o.gzip = true;
    writeDataset(dir.file("v.h5"), "/g/data", s, o);
    writeDataset(dir.file("v.h5"), "/g/other", s, {}, false);
    writeDataset(dir.file("v.h5"), "/flat", makeSynthetic({10, 9, 1}, SampleType::kUint8), {}, false);
    {  // a 2-D dataset and a compound one
        const hid_t f = H5Fopen(dir.file("v.h5").c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
        const hsize_t d2[2] = {4, 5};
        const hid_t sp2 = H5Screate_simple(2, d2, nullptr);
        const hid_t a = H5Dcreate2(f, "/image", H5T_NATIVE_UINT8, sp2, H5P_DEFAULT, H5P_DEFAULT,
                                   H5P_DEFAULT);
        H5Dclose(a);
        const hsize_t d3[3] = {2, 2, 2};
        const hid_t sp3 = H5Screate_simple(3, d3, nullptr);
        const hid_t ct = H5Tcreate(H5T_COMPOUND, 8);
        H5Tinsert(ct, "a", 0, H5T_NATIVE_FLOAT);
        H5Tinsert(ct, "b", 4, H5T_NATIVE_FLOAT);
        const hid_t c = H5Dcreate2(f, "/pairs", ct, sp3, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
        H5Dclose(c);
        H5Tclose(ct);
        H5Sclose(sp2);
        H5Sclose(sp3);
        H5Fclose(f);
    }
    const std::string v = dir.file("v.h5");
    expectH5Failure(dir, v + ":/g/nothere", {"v.h5", "no dataset /g/nothere", "/g/data"});
    expectH5Failure(dir, v + ":/nogroup/data", {"v.h5", "no group /nogroup"});
    expectH5Failure(dir, v + ":/g", {"v.h5", "/g is a group, not a dataset"});
    expectH5Failure(dir, v + ":/image", {"v.h5", "/image has 2 dimensions (4 x 5)"});
    expectH5Failure(dir, v + ":/pairs", {"v.h5", "8-byte compound values"});
    expectH5Failure(dir, v, {"v.h5", "which dataset?", "/g/data, /g/other"});
    writeFile(dir.file("fake.h5"), "not an HDF5 file at all");
    expectH5Failure(dir, dir.file("fake.h5") + ":/x", {"fake.h5", "not an HDF5 file"});
    expectH5Failure(dir, dir.file("none.h5") + ":/x", {"none.h5", "no such file"});

    // A corrupt compressed chunk: the bytes of chunk 3 of /g/data overwritten.
    {
        const hid_t f = H5Fopen(v.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
        const hid_t d = H5Dopen2(f, "/g/data", H5P_DEFAULT);
        haddr_t addr = 0;
        hsize_t size = 0, offset[3];
        unsigned mask = 0;
        const hid_t space = H5Dget_space(d);
        ASSERT_GE(H5Dget_chunk_info(d, space, 3, offset, &mask, &addr, &size), 0);
        H5Sclose(space);
        H5Dclose(d);
        H5Fclose(f);
        std::string bytes = readFile(v);
        ASSERT_LE(addr + size, bytes.size());
        for (hsize_t i = 0; i < size; ++i) bytes[addr + i] = char(0x5a ^ i);
        writeFile(v, bytes);
    }
    expectH5Failure(dir, v + ":/g/data", {"v.h5", "/g/data", "cannot read z-planes"});
}

}  // namespace
}  // namespace vmdsm::volume
