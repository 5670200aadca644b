// Every importer on the real files in ../shared/datasets (or $VMDSM_DATASETS_DIR), and on
// deliberately broken copies of them written to a temporary directory: truncated files and
// files with one wrong header field. The shared folder has no NRRD or MetaImage file, so those
// two importers read the real voxels through headers written here that point into the shared
// files (detached NRRD and .mhd with a header skip) or carry a real payload (attached NRRD,
// .mha). Each test skips with a message where the folder is absent.
//
// The payload checksums are the ones in each dataset's README.
#include <gtest/gtest.h>
#include <zlib.h>

#include <cstring>

#include "import_test_util.h"

namespace vmdsm::volume {
namespace {

using namespace testutil;

constexpr const char* kBetaGal = "betagal_cryoem_float32/betaGal.mrc";
constexpr const char* kBetaGalPayloadSha =
    "223f0971cf902712c413a3e81baa0e9935f10133638744a7438c9353230bd4bb";
constexpr const char* kBonsai = "bonsai_ct_uint8/bonsai.nii.gz";
constexpr const char* kHeadSq = "headsq_ct_int16/headsq_64x64x93_int16_le.raw.gz";
constexpr const char* kHeadSqSha = "35b0a0101e612dc83ff56295b09e1ac95c8462198def11a8db1297f8aed3e5f6";
constexpr const char* kIronProt = "ironprot_uint8/ironProt.vtk";
constexpr const char* kIronProtSha =
    "e55377a16495bebf926293ad9b79205b6c47ce45f73186dfeb79c980de58899f";
constexpr const char* kLidc = "lidc_chest_ct_uint8/lidc2_256x256x133_uint8.raw.gz";
constexpr const char* kLidcSha = "d697a46dadafc1b2e08b9c088e7e78b905c3ddfa602f397992f54cd593ec8b25";

// The whole decompressed content of a gzip file.
std::string gunzipFile(const std::string& path) {
    gzFile f = gzopen(path.c_str(), "rb");
    EXPECT_NE(f, nullptr) << path;
    std::string out;
    if (!f) return out;
    char buf[1 << 16];
    int n;
    while ((n = gzread(f, buf, sizeof buf)) > 0) out.append(buf, size_t(n));
    gzclose(f);
    return out;
}

// Bricks `path` (format from its name or contents) and returns the sha256 of the stored voxels
// in file order, or "" after recording a failure.
std::string brickedSha(const TempDir& dir, const std::string& path, InputFormat f = InputFormat::kAuto,
                       const std::optional<RawParams>& raw = std::nullopt) {
    auto src = importVolume(path, f, raw);
    EXPECT_TRUE(src.ok()) << src.message();
    if (!src.ok()) return "";
    const std::string out = dir.file("check.vmdsm");
    auto r = brickVolume(*src, out, quietOptions());
    EXPECT_TRUE(r.ok()) << r.message();
    if (!r.ok()) return "";
    auto vol = BrickedVolume::open(out);
    EXPECT_TRUE(vol.ok()) << vol.message();
    if (!vol.ok()) return "";
    return statsOf(*vol).sha256;
}

// `bytes` with the 4-byte little-endian int at `offset` replaced.
std::string withInt32(std::string bytes, size_t offset, int32_t v) {
    std::memcpy(bytes.data() + offset, &v, 4);
    return bytes;
}

std::string replaced(std::string s, const std::string& from, const std::string& to) {
    const size_t at = s.find(from);
    EXPECT_NE(at, std::string::npos) << "'" << from << "' not found";
    if (at != std::string::npos) s.replace(at, from.size(), to);
    return s;
}

TEST(RealDatasets, NrrdMetaImageAndRawReadTheRealVoxels) {
    const std::string beta = datasetPath(kBetaGal), iron = datasetPath(kIronProt),
                      lidc = datasetPath(kLidc);
    VMDSM_REQUIRE_DATASET(beta);
    VMDSM_REQUIRE_DATASET(iron);
    VMDSM_REQUIRE_DATASET(lidc);
    TempDir dir;
    // Raw, uncompressed, with a skip: the MRC's payload after its 1024-byte header.
    RawParams rp;
    rp.dims = {100, 100, 100};
    rp.type = SampleType::kFloat32;
    rp.skip = 1024;
    EXPECT_EQ(brickedSha(dir, beta, InputFormat::kRaw, rp), kBetaGalPayloadSha);
    // NRRD raw encoding, detached, with a byte skip into the shared file.
    writeFile(dir.file("beta.nhdr"),
              "NRRD0004\ntype: float\ndimension: 3\nsizes: 100 100 100\nspacings: 3.54 3.54 3.54\n"
              "encoding: raw\nendian: little\nbyte skip: 1024\ndata file: " + beta + "\n");
    EXPECT_EQ(brickedSha(dir, dir.file("beta.nhdr")), kBetaGalPayloadSha);
    // NRRD gzip encoding, attached: the lidc gzip stream after a header.
    const std::string lidcGz = readFile(lidc);
    writeFile(dir.file("lidc.nrrd"),
              "NRRD0005\ntype: uchar\ndimension: 3\nsizes: 256 256 133\n"
              "spacings: 1.40625 1.40625 2.5\nencoding: gzip\n\n" + lidcGz);
    EXPECT_EQ(brickedSha(dir, dir.file("lidc.nrrd")), kLidcSha);
    // MetaImage .mhd pointing into the MRC with HeaderSize.
    writeFile(dir.file("beta.mhd"),
              "ObjectType = Image\nNDims = 3\nDimSize = 100 100 100\nElementType = MET_FLOAT\n"
              "ElementSpacing = 3.54 3.54 3.54\nBinaryData = True\nBinaryDataByteOrderMSB = False\n"
              "HeaderSize = 1024\nElementDataFile = " + beta + "\n");
    EXPECT_EQ(brickedSha(dir, dir.file("beta.mhd")), kBetaGalPayloadSha);
    // MetaImage .mha with the ironProt voxels (bytes 209 .. 209 + 68^3 of the VTK file) inside.
    const std::string ironBytes = readFile(iron).substr(209, 68 * 68 * 68);
    writeFile(dir.file("iron.mha"),
              "ObjectType = Image\nNDims = 3\nDimSize = 68 68 68\nElementType = MET_UCHAR\n"
              "BinaryData = True\nElementDataFile = LOCAL\n" + ironBytes);
    EXPECT_EQ(brickedSha(dir, dir.file("iron.mha")), kIronProtSha);
    // The same as compressed MetaImage (zlib), to cover CompressedData on real voxels.
    const std::string z = deflateBytes(ironBytes, /*gzip=*/false);
    writeFile(dir.file("ironz.mha"),
              "ObjectType = Image\nNDims = 3\nDimSize = 68 68 68\nElementType = MET_UCHAR\n"
              "BinaryData = True\nCompressedData = True\nCompressedDataSize = " +
                  std::to_string(z.size()) + "\nElementDataFile = LOCAL\n" + z);
    EXPECT_EQ(brickedSha(dir, dir.file("ironz.mha")), kIronProtSha);
}

TEST(RealDatasets, TruncatedCopiesAreRefused) {
    for (const char* rel : {kBetaGal, kBonsai, kHeadSq, kIronProt, kLidc})
        VMDSM_REQUIRE_DATASET(datasetPath(rel));
    TempDir dir;
    const std::string mrc = readFile(datasetPath(kBetaGal));
    writeFile(dir.file("beta.mrc"), mrc.substr(0, mrc.size() / 2));
    expectFailure(dir.file("beta.mrc"), InputFormat::kAuto, {"beta.mrc", "truncated"});
    writeFile(dir.file("head.mrc"), mrc.substr(0, 600));
    expectFailure(dir.file("head.mrc"), InputFormat::kAuto, {"head.mrc", "1024"});

    const std::string vtk = readFile(datasetPath(kIronProt));
    writeFile(dir.file("iron.vtk"), vtk.substr(0, vtk.size() - 1000));
    expectFailure(dir.file("iron.vtk"), InputFormat::kAuto, {"iron.vtk", "truncated"});
    writeFile(dir.file("header.vtk"), vtk.substr(0, 120));
    expectFailure(dir.file("header.vtk"), InputFormat::kAuto, {"header.vtk"});

    // Cut gzip streams: found while streaming, after the output was created; nothing is left.
    const std::string bonsai = readFile(datasetPath(kBonsai));
    writeFile(dir.file("bonsai.nii.gz"), bonsai.substr(0, 300000));
    expectFailure(dir.file("bonsai.nii.gz"), InputFormat::kAuto, {"bonsai.nii.gz", "truncated"});
    // Only the gzip trailer (CRC and length) missing.
    writeFile(dir.file("trailer.nii.gz"), bonsai.substr(0, bonsai.size() - 4));
    expectFailure(dir.file("trailer.nii.gz"), InputFormat::kAuto, {"trailer.nii.gz", "truncated"});
    const std::string lidc = readFile(datasetPath(kLidc));
    writeFile(dir.file("lidc.raw.gz"), lidc.substr(0, lidc.size() / 3));
    RawParams lp;
    lp.dims = {256, 256, 133};
    expectFailure(dir.file("lidc.raw.gz"), InputFormat::kRaw, {"lidc.raw.gz", "truncated"}, lp);
    const std::string head = readFile(datasetPath(kHeadSq));
    writeFile(dir.file("headsq.raw.gz"), head.substr(0, head.size() - 50));
    RawParams hp;
    hp.dims = {64, 64, 93};
    hp.type = SampleType::kInt16;
    expectFailure(dir.file("headsq.raw.gz"), InputFormat::kRaw, {"headsq.raw.gz", "truncated"}, hp);
}

TEST(RealDatasets, CopiesWithOneWrongHeaderFieldAreRefused) {
    for (const char* rel : {kBetaGal, kBonsai, kHeadSq, kIronProt, kLidc})
        VMDSM_REQUIRE_DATASET(datasetPath(rel));
    TempDir dir;
    // MRC: MODE (word 4), NX (word 1), MAPC/MAPR (words 17, 18), NSYMBT (word 24).
    const std::string mrc = readFile(datasetPath(kBetaGal));
    writeFile(dir.file("mode.mrc"), withInt32(mrc, 12, 4));
    expectFailure(dir.file("mode.mrc"), InputFormat::kAuto, {"mode.mrc", "mode 4", "not supported"});
    writeFile(dir.file("nx.mrc"), withInt32(mrc, 0, 101));
    expectFailure(dir.file("nx.mrc"), InputFormat::kAuto, {"nx.mrc", "101 x 100 x 100", "truncated"});
    writeFile(dir.file("axes.mrc"), withInt32(withInt32(mrc, 64, 2), 68, 1));
    expectFailure(dir.file("axes.mrc"), InputFormat::kAuto, {"axes.mrc", "2,1,3", "not supported"});
    writeFile(dir.file("nsymbt.mrc"), withInt32(mrc, 92, 4000));
    expectFailure(dir.file("nsymbt.mrc"), InputFormat::kAuto, {"nsymbt.mrc", "truncated"});

    // NIfTI (decompressed copy of bonsai): datatype, dim[1], magic, vox_offset.
    const std::string nii = gunzipFile(datasetPath(kBonsai));
    ASSERT_EQ(nii.size(), 16777568u);
    auto withInt16 = [](std::string b, size_t off, int16_t v) {
        std::memcpy(b.data() + off, &v, 2);
        return b;
    };
    writeFile(dir.file("dt.nii"), withInt16(nii, 70, 32));
    expectFailure(dir.file("dt.nii"), InputFormat::kAuto, {"dt.nii", "datatype 32", "not supported"});
    writeFile(dir.file("dim.nii"), withInt16(nii, 42, 257));
    expectFailure(dir.file("dim.nii"), InputFormat::kAuto, {"dim.nii", "257 x 256 x 256", "truncated"});
    std::string magic = nii;
    std::memcpy(magic.data() + 344, "xyz\0", 4);
    writeFile(dir.file("magic.nii"), magic);
    expectFailure(dir.file("magic.nii"), InputFormat::kNifti, {"magic.nii", "bad magic"});
    float off = 100;  // below 352: inside the header
    std::string vox = nii;
    std::memcpy(vox.data() + 108, &off, 4);
    writeFile(dir.file("vox.nii"), vox);
    expectFailure(dir.file("vox.nii"), InputFormat::kAuto, {"vox.nii", "vox_offset"});

    // VTK: DIMENSIONS against POINT_DATA, dataset type, scalar type.
    const std::string vtk = readFile(datasetPath(kIronProt));
    writeFile(dir.file("dims.vtk"), replaced(vtk, "DIMENSIONS 68 68 68", "DIMENSIONS 68 68 69"));
    expectFailure(dir.file("dims.vtk"), InputFormat::kAuto, {"dims.vtk", "POINT_DATA 314432"});
    writeFile(dir.file("grid.vtk"), replaced(vtk, "STRUCTURED_POINTS", "STRUCTURED_GRID"));
    expectFailure(dir.file("grid.vtk"), InputFormat::kAuto, {"grid.vtk", "STRUCTURED_GRID", "not supported"});
    writeFile(dir.file("bit.vtk"), replaced(vtk, "unsigned_char", "bit"));
    expectFailure(dir.file("bit.vtk"), InputFormat::kAuto, {"bit.vtk", "'bit'", "not supported"});
    // The whole file gzipped: VTK (like NRRD and MetaImage) is read uncompressed, and says so.
    writeFile(dir.file("iron.vtk.gz"), gzipBytes(vtk));
    expectFailure(dir.file("iron.vtk.gz"), InputFormat::kAuto, {"iron.vtk.gz", "gunzip it first"});
    writeFile(dir.file("short.vtk"), replaced(vtk, "unsigned_char", "short"));
    expectFailure(dir.file("short.vtk"), InputFormat::kAuto, {"short.vtk", "truncated"});

    // Raw: dims and types that do not match the real size.
    writeFile(dir.file("lidc.raw.gz"), readFile(datasetPath(kLidc)));
    RawParams lp;
    lp.dims = {256, 256, 134};
    expectFailure(dir.file("lidc.raw.gz"), InputFormat::kRaw, {"lidc.raw.gz", "truncated", "voxel (0, 0, 133)"}, lp);
    lp.dims = {256, 256, 132};
    expectFailure(dir.file("lidc.raw.gz"), InputFormat::kRaw, {"lidc.raw.gz", "size mismatch", "65536 bytes more"}, lp);
    writeFile(dir.file("beta.raw"), mrc);
    RawParams bp;
    bp.dims = {100, 100, 100};
    bp.type = SampleType::kFloat32;  // the 1024-byte header not skipped
    expectFailure(dir.file("beta.raw"), InputFormat::kRaw, {"beta.raw", "size mismatch", "wrong dims, type or offset"}, bp);
    // A gzip file not named .gz: the message says so.
    writeFile(dir.file("headsq.raw"), readFile(datasetPath(kHeadSq)));
    RawParams hp;
    hp.dims = {64, 64, 93};
    hp.type = SampleType::kInt16;
    expectFailure(dir.file("headsq.raw"), InputFormat::kRaw, {"headsq.raw", "truncated", "starts like gzip"}, hp);

    // NRRD and MetaImage headers around the real data, with one wrong field each.
    const std::string headsq = datasetPath(kHeadSq), beta = datasetPath(kBetaGal);
    const std::string nhdr = "NRRD0004\ntype: short\ndimension: 3\nsizes: 64 64 93\n"
                             "spacings: 3.2 3.2 1.5\nencoding: gzip\nendian: little\ndata file: " +
                             headsq + "\n";
    writeFile(dir.file("ok.nhdr"), nhdr);
    EXPECT_EQ(brickedSha(dir, dir.file("ok.nhdr")), kHeadSqSha);
    writeFile(dir.file("sizes.nhdr"), replaced(nhdr, "sizes: 64 64 93", "sizes: 64 64 94"));
    expectFailure(dir.file("sizes.nhdr"), InputFormat::kAuto, {"truncated", "64 x 64 x 94"});
    writeFile(dir.file("enc.nhdr"), replaced(nhdr, "encoding: gzip", "encoding: raw"));
    expectFailure(dir.file("enc.nhdr"), InputFormat::kAuto, {"truncated", "starts like gzip", "not compressed"});
    writeFile(dir.file("bz.nhdr"), replaced(nhdr, "encoding: gzip", "encoding: bzip2"));
    expectFailure(dir.file("bz.nhdr"), InputFormat::kAuto, {"bz.nhdr", "unsupported encoding 'bzip2'"});
    const std::string mhd = "ObjectType = Image\nNDims = 3\nDimSize = 100 100 100\n"
                            "ElementType = MET_FLOAT\nBinaryData = True\nHeaderSize = 1024\n"
                            "ElementDataFile = " + beta + "\n";
    writeFile(dir.file("double.mhd"), replaced(mhd, "MET_FLOAT", "MET_DOUBLE"));
    expectFailure(dir.file("double.mhd"), InputFormat::kAuto, {"truncated", "float64"});
    writeFile(dir.file("ndims.mhd"), replaced(mhd, "NDims = 3", "NDims = 2"));
    expectFailure(dir.file("ndims.mhd"), InputFormat::kAuto, {"ndims.mhd", "NDims"});
}

}  // namespace
}  // namespace vmdsm::volume
