// DICOM importer: series written by DCMTK itself from a known volume (12-bit CT with an
// intercept, signed 16-bit, 16-bit with and without Smallest/LargestImagePixelValue, 8-bit in
// implicit VR, an integral and a non-integral slope, no rescale or spacing tags, and the transfer
// syntaxes big-endian explicit, deflate, RLE, JPEG lossless and JPEG-LS lossless; JPEG baseline
// and near-lossless JPEG-LS within their loss), with file
// names in another order than the slice positions, a coronal and a descending stack, and a
// DICOMDIR written by DCMTK's DicomDirInterface; checked voxel for voxel through the bricker;
// and the real headsq CT written as a JPEG-lossless series, checked against its README's
// checksum. Bad input: two series in one directory (and --array choosing one), a missing slice
// (uneven spacing), a slice of other dims, a duplicated position, RGB slices, a truncated slice,
// a non-DICOM file in the directory, an undecodable transfer syntax, pixel data that fails to
// decode, a pixel beyond its LargestImagePixelValue, bare datasets without the DICM marker, a
// directory without DICOM; each refused naming the file(s) and the reason, nothing left behind.
#include <gtest/gtest.h>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcddirif.h>
#include <dcmtk/dcmdata/dcrleerg.h>
#include <dcmtk/dcmdata/dctk.h>
#include <dcmtk/dcmjpeg/djencode.h>
#include <dcmtk/dcmjpeg/djrplol.h>
#include <dcmtk/dcmjpeg/djrploss.h>
#include <dcmtk/dcmjpls/djencode.h>
#include <dcmtk/dcmjpls/djrparam.h>

#include "import_test_util.h"

namespace vmdsm::volume {
namespace {

using namespace testutil;

struct DicomOptions {
    uint16_t bitsAllocated = 16, bitsStored = 12;
    bool signedPixels = false;
    double slope = 1, intercept = -1024;
    E_TransferSyntax xfer = EXS_LittleEndianExplicit;
    std::string series = "1.2.826.0.1.3680043.9.9999.1";
    std::string orientation = "1\\0\\0\\0\\1\\0";
    int axis = 2;  // the patient axis the positions advance along
    double dz = 2.5;
    // Set: slice z is at (−10, 20, 30) + z·step instead (an oblique stack); axis, dz unused.
    std::optional<std::array<double, 3>> step;
    bool rgb = false;
    // false: no RescaleSlope/RescaleIntercept, no PixelSpacing element.
    bool rescaleTags = true, spacingTag = true;
    int64_t span = 0;           // > 0: stored values in [0, span), not the whole BitsStored range
    bool declareRange = false;  // write each slice's Smallest/LargestImagePixelValue (unsigned)
    int64_t declareOffset = 0;  // added to the declared largest value (< 0: a wrong tag)
    bool noMeta = false;        // a bare dataset: no preamble, DICM marker or meta header
    uint16_t nearLossless = 0;  // JPEG-LS: the NEAR parameter (0: lossless)
};

// Raw stored values (within the bits), x fastest, z slowest.
std::vector<int32_t> rawValues(Dims3 d, const DicomOptions& o, uint32_t seed) {
    std::mt19937 rng(seed);
    std::vector<int32_t> v(d[0] * d[1] * d[2]);
    const int64_t span = o.span > 0 ? o.span : int64_t(1) << o.bitsStored;
    for (auto& x : v) {
        const int64_t r = int64_t(rng() % uint64_t(span));
        x = int32_t(o.signedPixels ? r - span / 2 : r);
    }
    return v;
}

// Writes slice z of the volume (`d` the slice's dims; z indexes `raw` of dims `d`).
void writeSlice(const std::string& path, Dims3 d, const std::vector<int32_t>& raw, uint64_t z,
                const DicomOptions& o) {
    DcmFileFormat ff;
    DcmDataset* ds = ff.getDataset();
    char uid[100];
    ds->putAndInsertString(DCM_SOPClassUID, UID_CTImageStorage);
    ds->putAndInsertString(DCM_SOPInstanceUID,
                           dcmGenerateUniqueIdentifier(uid, SITE_INSTANCE_UID_ROOT));
    ds->putAndInsertString(DCM_StudyInstanceUID, "1.2.826.0.1.3680043.9.9999.0");
    ds->putAndInsertString(DCM_SeriesInstanceUID, o.series.c_str());
    ds->putAndInsertString(DCM_SeriesNumber, o.series.substr(o.series.size() - 1).c_str());
    ds->putAndInsertString(DCM_SeriesDescription,
                           ("test " + o.series.substr(o.series.size() - 1)).c_str());
    ds->putAndInsertString(DCM_InstanceNumber, std::to_string(z + 1).c_str());
    ds->putAndInsertString(DCM_PatientName, "Phantom^Test");
    ds->putAndInsertString(DCM_PatientID, "P1");
    ds->putAndInsertString(DCM_StudyDate, "20260101");
    ds->putAndInsertString(DCM_StudyTime, "120000");
    ds->putAndInsertString(DCM_StudyID, "1");
    ds->putAndInsertString(DCM_AccessionNumber, "A1");
    ds->putAndInsertString(DCM_Modality, "CT");
    ds->putAndInsertUint16(DCM_Rows, uint16_t(d[1]));
    ds->putAndInsertUint16(DCM_Columns, uint16_t(d[0]));
    const uint16_t spp = o.rgb ? 3 : 1;
    ds->putAndInsertUint16(DCM_SamplesPerPixel, spp);
    ds->putAndInsertString(DCM_PhotometricInterpretation, spp == 1 ? "MONOCHROME2" : "RGB");
    if (spp == 3) ds->putAndInsertUint16(DCM_PlanarConfiguration, 0);
    ds->putAndInsertUint16(DCM_BitsAllocated, o.bitsAllocated);
    ds->putAndInsertUint16(DCM_BitsStored, o.bitsStored);
    ds->putAndInsertUint16(DCM_HighBit, uint16_t(o.bitsStored - 1));
    ds->putAndInsertUint16(DCM_PixelRepresentation, o.signedPixels ? 1 : 0);
    double pos[3] = {-10.0, 20.0, 30.0};
    if (o.step) {
        for (int a = 0; a < 3; ++a) pos[a] += double(z) * (*o.step)[size_t(a)];
    } else {
        pos[o.axis] += double(z) * o.dz;
    }
    char buf[256];
    std::snprintf(buf, sizeof buf, "%.6f\\%.6f\\%.6f", pos[0], pos[1], pos[2]);
    ds->putAndInsertString(DCM_ImagePositionPatient, buf);
    ds->putAndInsertString(DCM_ImageOrientationPatient, o.orientation.c_str());
    // Row spacing (y) \ column spacing (x).
    if (o.spacingTag) ds->putAndInsertString(DCM_PixelSpacing, "0.75\\0.5");
    if (o.rescaleTags) {
        std::snprintf(buf, sizeof buf, "%.10g", o.slope);
        ds->putAndInsertString(DCM_RescaleSlope, buf);
        std::snprintf(buf, sizeof buf, "%.10g", o.intercept);
        ds->putAndInsertString(DCM_RescaleIntercept, buf);
    }
    const uint64_t plane = d[0] * d[1], n = plane * spp;
    if (o.declareRange) {
        const auto first = raw.begin() + long(z * plane);
        const auto [mn, mx] = std::minmax_element(first, first + long(plane));
        ds->putAndInsertUint16(DCM_SmallestImagePixelValue, Uint16(*mn));
        ds->putAndInsertUint16(DCM_LargestImagePixelValue, Uint16(*mx + o.declareOffset));
    }
    if (o.bitsAllocated == 16) {
        std::vector<Uint16> px(n);
        for (uint64_t i = 0; i < n; ++i) px[i] = Uint16(raw[z * plane + i / spp] & 0xffff);
        ASSERT_TRUE(ds->putAndInsertUint16Array(DCM_PixelData, px.data(), n).good());
    } else {
        std::vector<Uint8> px(n);
        for (uint64_t i = 0; i < n; ++i) px[i] = Uint8(raw[z * plane + i / spp] & 0xff);
        ASSERT_TRUE(ds->putAndInsertUint8Array(DCM_PixelData, px.data(), n).good());
    }
    if (DcmXfer(o.xfer).isEncapsulated()) {
        DJ_RPLossless jpeg;
        DJ_RPLossy baseline(95);
        DJLSRepresentationParameter jpegLs(o.nearLossless, o.nearLossless == 0);
        const DcmRepresentationParameter* rp = nullptr;
        if (o.xfer == EXS_JPEGProcess14SV1) rp = &jpeg;
        if (o.xfer == EXS_JPEGProcess1) rp = &baseline;
        if (o.xfer == EXS_JPEGLSLossless || o.xfer == EXS_JPEGLSLossy) rp = &jpegLs;
        const OFCondition c = ds->chooseRepresentation(o.xfer, rp);
        ASSERT_TRUE(c.good()) << c.text();
        ASSERT_TRUE(ds->canWriteXfer(o.xfer));
    }
    const OFCondition c =
        o.noMeta ? ds->saveFile(path.c_str(), o.xfer) : ff.saveFile(path.c_str(), o.xfer);
    ASSERT_TRUE(c.good()) << path << ": " << c.text();
}

// The series in dir (created), files named so that name order is the reverse of z order.
void writeSeries(const fs::path& dir, Dims3 d, const std::vector<int32_t>& raw,
                 const DicomOptions& o, const std::string& stem = "IM") {
    fs::create_directories(dir);
    for (uint64_t z = 0; z < d[2]; ++z)
        writeSlice((dir / (stem + std::to_string(1000 - z))).string(), d, raw, z, o);
}

Synthetic expected(Dims3 d, const std::vector<int32_t>& raw, const DicomOptions& o,
                   SampleType t) {
    Synthetic s;
    s.dims = d;
    s.type = t;
    for (int32_t r : raw)
        s.v.push_back(t == SampleType::kFloat32 ? double(float(r * o.slope + o.intercept))
                                                : r * o.slope + o.intercept);
    return s;
}

void registerEncoders() {
    static const bool once = [] {
        DcmRLEEncoderRegistration::registerCodecs();
        DJEncoderRegistration::registerCodecs();
        // Raw (not "cooked") encoding without FF padding: DCMTK 3.6.7's cooked JPEG-LS path
        // writes before its buffer in fixPaddingIfNecessary (found by valgrind).
        DJLSEncoderRegistration::registerCodecs(0, 0, 0, 0, /*preferCookedEncoding=*/OFFalse, 0,
                                                OFTrue, EJLSUC_default, OFFalse,
                                                DJLSCodecParameter::interleaveDefault,
                                                /*useFFbitstreamPadding=*/OFFalse);
        return true;
    }();
    (void)once;
}

TEST(ImportDicom, SeriesOfEveryKindAndTransferSyntax) {
    registerEncoders();
    TempDir dir;
    const Dims3 d{14, 11, 9};
    struct Case {
        const char* name;
        DicomOptions o;
        SampleType type;
    };
    std::vector<Case> cases;
    cases.push_back({"ct12", DicomOptions{}, SampleType::kInt16});
    DicomOptions s16;
    s16.bitsStored = 16;
    s16.signedPixels = true;
    s16.intercept = 0;
    cases.push_back({"signed16", s16, SampleType::kInt16});
    DicomOptions u16;  // 16 bits stored with an intercept: int32, stored as float32 (exact)
    u16.bitsStored = 16;
    cases.push_back({"u16", u16, SampleType::kInt32});
    DicomOptions u16declared = u16;  // the same with Smallest/LargestImagePixelValue: int16
    u16declared.span = 20000;
    u16declared.declareRange = true;
    cases.push_back({"u16declared", u16declared, SampleType::kInt16});
    DicomOptions u8;
    u8.bitsAllocated = 8;
    u8.bitsStored = 8;
    u8.intercept = 0;
    u8.xfer = EXS_LittleEndianImplicit;  // 8-bit pixels in an OW element
    cases.push_back({"u8implicit", u8, SampleType::kUint8});
    DicomOptions slope2;
    slope2.slope = 2;
    slope2.intercept = -3000;
    cases.push_back({"slope2", slope2, SampleType::kInt16});
    DicomOptions slope;
    slope.slope = 0.5;
    slope.intercept = 1.25;
    cases.push_back({"slope", slope, SampleType::kFloat32});
    DicomOptions big;
    big.xfer = EXS_BigEndianExplicit;
    cases.push_back({"bigendian", big, SampleType::kInt16});
    DicomOptions deflate;
    deflate.xfer = EXS_DeflatedLittleEndianExplicit;
    cases.push_back({"deflate", deflate, SampleType::kInt16});
    DicomOptions rle;
    rle.xfer = EXS_RLELossless;
    cases.push_back({"rle", rle, SampleType::kInt16});
    DicomOptions jpeg;
    jpeg.xfer = EXS_JPEGProcess14SV1;
    jpeg.intercept = 0;
    cases.push_back({"jpegll", jpeg, SampleType::kUint16});
    DicomOptions jpegLs;
    jpegLs.xfer = EXS_JPEGLSLossless;
    cases.push_back({"jpegls", jpegLs, SampleType::kInt16});
    DicomOptions coronal;
    coronal.orientation = "1\\0\\0\\0\\0\\-1";  // normal = +y
    coronal.axis = 1;
    coronal.dz = 1.5;
    cases.push_back({"coronal", coronal, SampleType::kInt16});
    DicomOptions bare;  // no rescale or spacing tags: slope 1, intercept 0, x/y spacing 1
    bare.rescaleTags = bare.spacingTag = false;
    bare.intercept = 0;
    cases.push_back({"bare", bare, SampleType::kUint16});
    DicomOptions descending;  // positions decreasing along the normal as z grows in `raw`
    descending.dz = -2.5;
    cases.push_back({"descending", descending, SampleType::kInt16});
    for (const Case& c : cases) {
        SCOPED_TRACE(c.name);
        const auto raw = rawValues(d, c.o, 17);
        writeSeries(dir.path() / c.name, d, raw, c.o);
        auto src = importDicom(dir.file(c.name));
        ASSERT_TRUE(src.ok()) << src.message();
        EXPECT_NEAR(src->spacing[0], c.o.spacingTag ? 0.5 : 1.0, 1e-9);
        EXPECT_NEAR(src->spacing[1], c.o.spacingTag ? 0.75 : 1.0, 1e-9);
        EXPECT_NEAR(src->spacing[2], std::fabs(c.o.dz), 1e-6);
        if (c.o.dz > 0) {
            importAndCheck(dir.file(c.name), InputFormat::kAuto, expected(d, raw, c.o, c.type));
        } else {
            // Sorted by position, the slices come out in the reverse of `raw`'s z order.
            std::vector<int32_t> flipped(raw.size());
            const uint64_t plane = d[0] * d[1];
            for (uint64_t z = 0; z < d[2]; ++z)
                std::copy_n(raw.begin() + long((d[2] - 1 - z) * plane), plane,
                            flipped.begin() + long(z * plane));
            importAndCheck(dir.file(c.name), InputFormat::kAuto,
                           expected(d, flipped, c.o, c.type));
        }
    }
}

// The real headsq CT (../shared/datasets) as a DICOM series: slices in shuffled file-name order,
// JPEG lossless, PixelSpacing 3.2 and 1.5 mm between positions; the bricked voxels must hash to
// the README's checksum (all values are in 0..3926, so uint16 and int16 bytes agree).
TEST(ImportDicom, RealHeadCtAsASeries) {
    const std::string path = datasetPath("headsq_ct_int16/headsq_64x64x93_int16_le.raw.gz");
    VMDSM_REQUIRE_DATASET(path);
    registerEncoders();
    gzFile gz = gzopen(path.c_str(), "rb");
    ASSERT_NE(gz, nullptr);
    std::string bytes(64 * 64 * 93 * 2, '\0');
    ASSERT_EQ(gzread(gz, bytes.data(), unsigned(bytes.size())), int(bytes.size()));
    gzclose(gz);
    const Dims3 d{64, 64, 93};
    std::vector<int32_t> raw(d[0] * d[1] * d[2]);
    for (size_t i = 0; i < raw.size(); ++i) {
        int16_t v;
        std::memcpy(&v, bytes.data() + 2 * i, 2);
        raw[i] = v;
    }
    DicomOptions o;
    o.intercept = 0;
    o.dz = 1.5;
    o.xfer = EXS_JPEGProcess14SV1;
    TempDir dir;
    fs::create_directories(dir.path() / "headsq");
    std::vector<uint64_t> order(d[2]);
    for (uint64_t z = 0; z < d[2]; ++z) order[z] = z;
    std::shuffle(order.begin(), order.end(), std::mt19937(7));
    for (uint64_t z = 0; z < d[2]; ++z)
        writeSlice(dir.file("headsq/S" + std::to_string(order[z])), d, raw, z, o);
    auto src = importDicom(dir.file("headsq"));
    ASSERT_TRUE(src.ok()) << src.message();
    EXPECT_EQ(src->dims, d);
    EXPECT_NEAR(src->spacing[2], 1.5, 1e-6);
    const std::string out = dir.file("headsq.vmdsm");
    auto r = brickVolume(*src, out, quietOptions());
    ASSERT_TRUE(r.ok()) << r.message();
    auto vol = BrickedVolume::open(out);
    ASSERT_TRUE(vol.ok()) << vol.message();
    EXPECT_EQ(statsOf(*vol).sha256,
              "35b0a0101e612dc83ff56295b09e1ac95c8462198def11a8db1297f8aed3e5f6");
}

// Lossy syntaxes decode to the lossy values: JPEG baseline (8-bit) and near-lossless JPEG-LS
// (NEAR = 2: every value within 2 of the original), both on a smooth volume. DCMTK's lossy
// JPEG encoder rescales the pixels and writes a RescaleIntercept (the minimum), so this also
// checks that the intercept is applied. (Valgrind: DCMTK 3.6.7's near-lossless JPEG-LS encoder
// writes one uninitialised pad byte after the end-of-image marker; decoders never read it.)
TEST(ImportDicom, LossySyntaxesDecodeNearTheOriginal) {
    registerEncoders();
    TempDir dir;
    const Dims3 d{32, 24, 5};
    std::vector<int32_t> raw(d[0] * d[1] * d[2]);
    for (uint64_t z = 0; z < d[2]; ++z)
        for (uint64_t y = 0; y < d[1]; ++y)
            for (uint64_t x = 0; x < d[0]; ++x)
                raw[x + d[0] * (y + d[1] * z)] = int32_t(40 + 4 * x + 3 * y + 5 * z);
    struct Case {
        const char* name;
        E_TransferSyntax xfer;
        double tolerance;
    };
    for (const Case& c :
         {Case{"baseline", EXS_JPEGProcess1, 8.0}, Case{"nearls", EXS_JPEGLSLossy, 2.0}}) {
        SCOPED_TRACE(c.name);
        DicomOptions o;
        o.bitsAllocated = o.bitsStored = 8;
        o.intercept = 0;
        o.xfer = c.xfer;
        o.nearLossless = 2;
        writeSeries(dir.path() / c.name, d, raw, o);
        auto src = importDicom(dir.file(c.name));
        ASSERT_TRUE(src.ok()) << src.message();
        const std::string out = dir.file(std::string(c.name) + ".vmdsm");
        auto r = brickVolume(*src, out, quietOptions());
        ASSERT_TRUE(r.ok()) << r.message();
        auto vol = BrickedVolume::open(out);
        ASSERT_TRUE(vol.ok()) << vol.message();
        double worst = 0;
        uint64_t differ = 0;
        for (uint64_t z = 0; z < d[2]; ++z)
            for (uint64_t y = 0; y < d[1]; ++y)
                for (uint64_t x = 0; x < d[0]; ++x) {
                    const double e =
                        std::fabs(vol->voxel(x, y, z) - raw[x + d[0] * (y + d[1] * z)]);
                    worst = std::max(worst, e);
                    differ += e != 0;
                }
        EXPECT_LE(worst, c.tolerance);
        EXPECT_GT(differ, 0u) << "expected a lossy encoding";
    }
}

TEST(ImportDicom, DicomdirWrittenByDcmtk) {
    TempDir dir;
    const Dims3 d{12, 10, 7};
    const DicomOptions o;
    const auto raw = rawValues(d, o, 5);
    writeSeries(dir.path() / "cd" / "SERIES1", d, raw, o);
    DicomDirInterface ddi;
    ddi.enableInventMode(OFTrue);
    const std::string dicomdir = dir.file("cd/DICOMDIR");
    ASSERT_TRUE(
        ddi.createNewDicomDir(DicomDirInterface::AP_GeneralPurpose, dicomdir.c_str()).good());
    for (uint64_t z = 0; z < d[2]; ++z) {
        const std::string rel = "SERIES1/IM" + std::to_string(1000 - z);
        const OFCondition c = ddi.addDicomFile(rel.c_str(), dir.file("cd").c_str());
        ASSERT_TRUE(c.good()) << rel << ": " << c.text();
    }
    ASSERT_TRUE(ddi.writeDicomDir().good());
    ASSERT_TRUE(fs::exists(dicomdir));
    // The DICOMDIR itself, and the folder holding it.
    importAndCheck(dicomdir, InputFormat::kAuto, expected(d, raw, o, SampleType::kInt16));
    importAndCheck(dir.file("cd"), InputFormat::kAuto, expected(d, raw, o, SampleType::kInt16));
    auto src = importDicom(dir.file("cd"));
    ASSERT_TRUE(src.ok()) << src.message();
    EXPECT_EQ(src->headerPath, dicomdir);
    // A reference to a file that is gone.
    fs::remove(dir.path() / "cd" / "SERIES1" / "IM997");
    expectFailure(dicomdir, InputFormat::kDicom,
                  {"DICOMDIR: references", "IM997", "does not exist"});
}

// Orientation: ImageOrientationPatient (row, column directions), PixelSpacing and the sorted
// slices' ImagePositionPatient give the index-to-world transform in LPS, checked against
// transforms worked out by hand; the rescale is recorded as the value scale. (The slices are
// sorted along row × column, so a DICOM transform is never left-handed.) A non-orthogonal or
// non-unit orientation is refused naming the file and the field.
TEST(ImportDicom, OrientationFromTheSeries) {
    TempDir dir;
    const Dims3 d{5, 4, 3};
    auto load = [&](const std::string& name, const DicomOptions& o) {
        writeSeries(dir.path() / name, d, rawValues(d, o, 5), o);
        return importDicom(dir.file(name));
    };
    // Axial: i → 0.5 x (column spacing), j → 0.75 y (row spacing), k → 2.5 z.
    auto axial = load("axial", DicomOptions{});
    ASSERT_TRUE(axial.ok()) << axial.message();
    ASSERT_TRUE(axial->indexToWorld.has_value());
    EXPECT_EQ(axial->indexToWorld->space, "LPS");
    expectTransform(*axial->indexToWorld, {{{0.5, 0, 0, -10}, {0, 0.75, 0, 20}, {0, 0, 2.5, 30}}});
    ASSERT_TRUE(axial->valueScale.has_value());
    EXPECT_EQ(axial->valueScale->slope, 1);
    EXPECT_EQ(axial->valueScale->intercept, -1024);
    // Coronal: columns down (−z), slices along +y = row × column.
    DicomOptions coronal;
    coronal.orientation = "1\\0\\0\\0\\0\\-1";
    coronal.axis = 1;
    coronal.dz = 1.5;
    auto cor = load("coronal", coronal);
    ASSERT_TRUE(cor.ok()) << cor.message();
    expectTransform(*cor->indexToWorld, {{{0.5, 0, 0, -10}, {0, 0, 1.5, 20}, {0, -0.75, 0, 30}}});
    // Descending positions: sorted, the first voxel is the last slice written.
    DicomOptions desc;
    desc.dz = -2.5;
    auto de = load("descending", desc);
    ASSERT_TRUE(de.ok()) << de.message();
    expectTransform(*de->indexToWorld, {{{0.5, 0, 0, -10}, {0, 0.75, 0, 20}, {0, 0, 2.5, 25}}});
    // Oblique: rows at 30° in the axial plane, columns down; the normal row × column is
    // (−sin 30°, cos 30°, 0), the slices 2 mm apart along it.
    const double c = std::cos(M_PI / 6), sn = std::sin(M_PI / 6);
    DicomOptions obl;
    char buf[128];
    std::snprintf(buf, sizeof buf, "%.10f\\%.10f\\0\\0\\0\\-1", c, sn);
    obl.orientation = buf;
    obl.step = std::array<double, 3>{-2 * sn, 2 * c, 0};
    obl.slope = 0.5;
    obl.intercept = 1.25;
    auto ob = load("oblique", obl);
    ASSERT_TRUE(ob.ok()) << ob.message();
    expectTransform(*ob->indexToWorld, {{{0.5 * c, 0, -2 * sn, -10},
                                         {0.5 * sn, 0, 2 * c, 20},
                                         {0, -0.75, 0, 30}}}, 1e-5);
    EXPECT_NEAR(ob->spacing[2], 2.0, 1e-5);
    EXPECT_GT(ob->indexToWorld->determinant(), 0);
    ASSERT_TRUE(ob->valueScale.has_value());
    EXPECT_EQ(ob->valueScale->slope, 0.5);
    EXPECT_EQ(ob->valueScale->intercept, 1.25);
    EXPECT_EQ(ob->valueScale->from, "DICOM RescaleSlope/RescaleIntercept");
    // Into the .vmdsm header and back.
    auto r = brickVolume(*ob, dir.file("ob.vmdsm"), quietOptions());
    ASSERT_TRUE(r.ok()) << r.message();
    auto vol = BrickedVolume::open(dir.file("ob.vmdsm"));
    ASSERT_TRUE(vol.ok()) << vol.message();
    ASSERT_TRUE(vol->header().indexToWorld.has_value());
    EXPECT_EQ(*vol->header().indexToWorld, *ob->indexToWorld);
    ASSERT_TRUE(vol->header().valueScale.has_value());
    EXPECT_EQ(*vol->header().valueScale, *ob->valueScale);
    // No rescale tags: no value scale.
    DicomOptions bare;
    bare.rescaleTags = false;
    bare.intercept = 0;
    auto ba = load("bare", bare);
    ASSERT_TRUE(ba.ok()) << ba.message();
    EXPECT_FALSE(ba->valueScale.has_value());

    // Bad orientations.
    DicomOptions skew;
    skew.orientation = "1\\0\\0\\0.1\\0.995\\0";  // unit, but 84° apart
    writeSeries(dir.path() / "skew", d, rawValues(d, skew, 5), skew);
    expectFailure(dir.file("skew"), InputFormat::kDicom,
                  {"skew/IM", "ImageOrientationPatient 1\\0\\0\\0.1\\0.995\\0",
                   "not orthogonal"});
    DicomOptions scaled;
    scaled.orientation = "2\\0\\0\\0\\1\\0";
    writeSeries(dir.path() / "scaled", d, rawValues(d, scaled, 5), scaled);
    expectFailure(dir.file("scaled"), InputFormat::kDicom,
                  {"scaled/IM", "ImageOrientationPatient", "lengths 2 and 1", "unit vectors"});
}

TEST(ImportDicom, BadSeriesFailClearly) {
    TempDir dir;
    const Dims3 d{8, 7, 6};
    const DicomOptions o;
    const auto raw = rawValues(d, o, 3);
    // Two series in one directory; --array picks one by UID or SeriesNumber.
    writeSeries(dir.path() / "two", d, raw, o);
    DicomOptions other = o;
    other.series = "1.2.826.0.1.3680043.9.9999.2";
    writeSeries(dir.path() / "two", d, raw, other, "B");
    expectFailure(dir.file("two"), InputFormat::kDicom,
                  {"two: holds 2 series", "1.2.826.0.1.3680043.9.9999.1",
                   "1.2.826.0.1.3680043.9.9999.2", "6 files", "--array"});
    for (const std::string pick : {"1.2.826.0.1.3680043.9.9999.2", "2"}) {
        auto src = importVolume(dir.file("two"), InputFormat::kAuto, std::nullopt, {pick});
        ASSERT_TRUE(src.ok()) << src.message();
        EXPECT_NE(src->codec.find("9999.2"), std::string::npos) << src->codec;
    }
    auto none = importVolume(dir.file("two"), InputFormat::kDicom, std::nullopt, {"7"});
    ASSERT_FALSE(none.ok());
    EXPECT_NE(none.message().find("no series with SeriesInstanceUID or SeriesNumber 7"),
              std::string::npos)
        << none.message();
    // A missing slice.
    writeSeries(dir.path() / "gap", d, raw, o);
    fs::remove(dir.path() / "gap" / "IM997");
    expectFailure(dir.file("gap"), InputFormat::kDicom,
                  {"gap: uneven slice spacing", "IM998 and IM996 are 5 apart",
                   "the other slices 2.5", "missing slice"});
    // A slice of other dims.
    writeSeries(dir.path() / "dims", d, raw, o);
    writeSlice(dir.file("dims/IM998"), {8, 6, 6}, raw, 2, o);
    expectFailure(dir.file("dims"), InputFormat::kDicom,
                  {"dims/IM998: 8 x 6 pixels", "is 8 x 7", "every slice of a series must match"});
    // Two slices at one position.
    writeSeries(dir.path() / "dup", d, raw, o);
    writeSlice(dir.file("dup/IM0"), d, raw, 3, o);
    expectFailure(dir.file("dup"), InputFormat::kDicom, {"at the same position", "duplicated"});
    // RGB.
    DicomOptions rgb = o;
    rgb.rgb = true;
    rgb.bitsAllocated = rgb.bitsStored = 8;
    writeSeries(dir.path() / "rgb", d, rawValues(d, rgb, 1), rgb);
    expectFailure(dir.file("rgb"), InputFormat::kDicom,
                  {"3 samples per pixel", "photometric 'RGB'", "grey-scale"});
    // A truncated slice: refused by name while headers are read (not skipped, which would make
    // it a missing slice or silently drop an end slice).
    writeSeries(dir.path() / "cut", d, raw, o);
    const std::string cut = dir.file("cut/IM995");
    fs::resize_file(cut, fs::file_size(cut) - 20);
    expectFailure(dir.file("cut"), InputFormat::kAuto,
                  {"cut/IM995: corrupt or truncated DICOM file (DCMTK: "});
    // A file that is not DICOM among the slices.
    writeSeries(dir.path() / "stray", d, raw, o);
    writeFile(dir.file("stray/notes.txt"), "scanned on Tuesday\n");
    expectFailure(dir.file("stray"), InputFormat::kAuto,
                  {"stray/notes.txt: not a DICOM file", "no DICM marker"});
    // Files without the DICM marker (bare datasets, as older systems write): not detected from
    // the directory, read with --format dicom.
    DicomOptions bare = o;
    bare.noMeta = true;
    bare.xfer = EXS_LittleEndianImplicit;
    writeSeries(dir.path() / "nometa", d, raw, bare);
    ASSERT_FALSE(readFile(dir.file("nometa/IM1000")).substr(128, 4) == "DICM");
    expectFailure(dir.file("nometa"), InputFormat::kAuto, {"nometa: is a directory without"});
    importAndCheck(dir.file("nometa"), InputFormat::kDicom,
                   expected(d, raw, bare, SampleType::kInt16));
    // Hidden files are ignored.
    fs::remove(dir.path() / "stray" / "notes.txt");
    writeFile(dir.file("stray/.DS_Store"), "junk");
    EXPECT_TRUE(importDicom(dir.file("stray")).ok());
    // A transfer syntax without a decoder: an RLE series relabelled JPEG 2000 in its meta header.
    registerEncoders();
    DicomOptions rle = o;
    rle.xfer = EXS_RLELossless;
    writeSeries(dir.path() / "j2k", d, raw, rle);
    {
        DcmFileFormat ff;
        const std::string f = dir.file("j2k/IM998");
        ASSERT_TRUE(ff.loadFile(f.c_str()).good());
        ff.getMetaInfo()->putAndInsertString(DCM_TransferSyntaxUID,
                                             UID_JPEG2000LosslessOnlyTransferSyntax);
        ASSERT_TRUE(ff.saveFile(f.c_str(), EXS_RLELossless, EET_ExplicitLength, EGL_recalcGL,
                                EPD_noChange, 0, 0, EWM_dontUpdateMeta)
                        .good());
    }
    expectFailure(dir.file("j2k"), InputFormat::kAuto,
                  {"j2k/IM998: transfer syntax JPEG 2000", "cannot decode"});
    // Pixel data that only fails when decoded (an RLE header claiming 7 segments where 16-bit
    // grey needs 2): the import succeeds, the bricking fails on that slice, nothing is left.
    writeSeries(dir.path() / "badrle", d, raw, rle);
    {
        const std::string f = dir.file("badrle/IM997");
        std::string bytes = readFile(f);
        const std::string rleHeader("\x02\x00\x00\x00\x40\x00\x00\x00", 8);
        const size_t at = bytes.find(rleHeader);
        ASSERT_NE(at, std::string::npos);
        bytes[at] = '\x07';
        writeFile(f, bytes);
    }
    ASSERT_TRUE(importDicom(dir.file("badrle")).ok());
    expectFailure(dir.file("badrle"), InputFormat::kAuto,
                  {"badrle/IM997: cannot decode the pixel data (transfer syntax RLE Lossless)"});
    // A LargestImagePixelValue below a slice's largest pixel, where the tags chose int16.
    DicomOptions lying = o;
    lying.bitsStored = 16;
    lying.span = 20000;
    lying.declareRange = true;
    const auto lyingRaw = rawValues(d, lying, 9);
    writeSeries(dir.path() / "lying", d, lyingRaw, lying);
    lying.declareOffset = -1;
    writeSlice(dir.file("lying/IM998"), d, lyingRaw, 2, lying);
    {
        auto src = importDicom(dir.file("lying"));
        ASSERT_TRUE(src.ok()) << src.message();
        EXPECT_EQ(src->sampleType, SampleType::kInt16);
    }
    expectFailure(dir.file("lying"), InputFormat::kAuto,
                  {"lying/IM998: pixel (",
                   "outside the slice's SmallestImagePixelValue..LargestImagePixelValue"});
    // No DICOM at all; one file rather than a directory.
    fs::create_directories(dir.path() / "none");
    writeFile(dir.file("none/readme.txt"), "no DICOM here");
    expectFailure(dir.file("none"), InputFormat::kAuto,
                  {"none: is a directory without .tif/.tiff or DICOM files"});
    expectFailure(dir.file("none"), InputFormat::kDicom, {"none/readme.txt: not a DICOM file"});
    fs::create_directories(dir.path() / "nested" / "series");
    expectFailure(dir.file("nested"), InputFormat::kDicom,
                  {"nested: no files in the directory (subdirectories are not searched"});
    expectFailure(dir.file("gap/IM998"), InputFormat::kAuto,
                  {"gap/IM998: a DICOM series is read from a directory"});
}

}  // namespace
}  // namespace vmdsm::volume
