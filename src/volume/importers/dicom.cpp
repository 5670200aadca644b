// DICOM series through DCMTK (importers.h): single-frame grey-scale slices of one series, from a
// directory or from the files a DICOMDIR references. At import every file's header is read (its
// pixel data is skipped, not loaded): a file that DCMTK cannot parse is refused by name (a stray
// or truncated file would otherwise become a missing slice), DICOM objects without pixel data are
// skipped and noted, and a second SeriesInstanceUID is refused naming both series unless
// --array picks one. The slices are ordered by ImagePositionPatient projected on the slice
// normal (the cross product of the ImageOrientationPatient row and column directions). Spacing:
// x and y from PixelSpacing (row spacing \ column spacing, so x = the second value), z from the
// positions, which must be evenly spaced (a missing or duplicated slice is refused, not
// resampled). Orientation: ImageOrientationPatient (refused unless two orthogonal unit vectors),
// the slice normal and the first slice's ImagePositionPatient give the index-to-world transform
// in LPS, DICOM's patient space. Values are the stored values mapped by
// RescaleSlope/RescaleIntercept (recorded as the header's value_scale): an integer type when
// every slope and intercept is an integer (the narrowest of uint8, uint16, int16 that holds the
// range BitsStored allows after rescaling, else int32, which the bricker stores as
// float32 when exact), else float32. The decoder loads one slice at a time and lets DCMTK decode
// its transfer syntax (uncompressed in either byte order, deflate, RLE, JPEG baseline, extended
// and lossless, JPEG-LS; JPEG 2000 is not in DCMTK's free toolkit).
//
// DCMTK's codec registration and its logger are process-global: both are set up once (the
// logger switched off; its messages come back to us as OFCondition texts). Everything else runs
// on the calling thread.
#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dccodec.h>
#include <dcmtk/dcmdata/dcrledrg.h>
#include <dcmtk/dcmdata/dctk.h>
#include <dcmtk/dcmjpeg/djdecode.h>
#include <dcmtk/dcmjpls/djdecode.h>
#include <dcmtk/oflog/oflog.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <vector>

#include "volume/importers/importers.h"
#include "volume/importers/text_fields.h"

namespace vmdsm::volume {

namespace {

namespace fs = std::filesystem;

// Pixel data longer than this stays in the file while headers are read.
constexpr Uint32 kHeaderReadLength = 4096;

void setUpDcmtk() {
    static const bool once = [] {
        OFLog::configure(OFLogger::OFF_LOG_LEVEL);
        DcmRLEDecoderRegistration::registerCodecs();
        DJDecoderRegistration::registerCodecs();
        DJLSDecoderRegistration::registerCodecs();
        return true;
    }();
    (void)once;
}

std::string nameOf(const std::string& path) { return fs::path(path).filename().string(); }

// A position or spacing for a message: "2.5", not std::to_string's "2.500000".
std::string num(double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%.10g", v);
    return b;
}

struct SliceHeader {
    std::string file, series, seriesNumber, description, photometric, xfer;
    E_TransferSyntax xferId = EXS_Unknown;
    uint64_t fileBytes = 0;
    uint16_t rows = 0, cols = 0, bitsAllocated = 0, bitsStored = 0, highBit = 0;
    uint16_t signedPixels = 0, samples = 1;
    int64_t frames = 1;
    std::array<double, 3> position{};
    std::array<double, 6> orientation{1, 0, 0, 0, 1, 0};
    std::array<double, 2> pixelSpacing{1, 1};  // row spacing (y), column spacing (x)
    bool hasPosition = false, hasOrientation = false, hasSpacing = false;
    double slope = 1, intercept = 0;
    // SmallestImagePixelValue / LargestImagePixelValue: stored values, if the slice has them.
    std::optional<int64_t> smallest, largest;
    double along = 0;  // position on the slice normal
};

std::string str(DcmItem* ds, const DcmTagKey& tag) {
    OFString v;
    return ds->findAndGetOFStringArray(tag, v).good() ? std::string(v.c_str()) : std::string();
}

// DCMTK's findAndGet* zero their output when the element is absent; these keep the default.
uint16_t u16(DcmItem* ds, const DcmTagKey& tag, uint16_t otherwise) {
    Uint16 v = 0;
    return ds->findAndGetUint16(tag, v).good() ? v : otherwise;
}
std::optional<double> f64(DcmItem* ds, const DcmTagKey& tag, unsigned long i = 0) {
    Float64 v = 0;
    if (ds->findAndGetFloat64(tag, v, i).good()) return v;
    return std::nullopt;
}

bool hasDicmMarker(const std::string& path) {
    auto head = text::readFilePrefix(path, 132);
    return head && head->size() == 132 && head->compare(128, 4, "DICM") == 0;
}

// Why DCMTK could not parse `path`, phrased for the user.
Error unreadable(const std::string& path, const OFCondition& c) {
    if (!hasDicmMarker(path))
        return fail(path, ": not a DICOM file (no DICM marker at byte 128 and DCMTK cannot parse "
                          "it: ", c.text(), "); only DICOM files may be in a series directory");
    return fail(path, ": corrupt or truncated DICOM file (DCMTK: ", c.text(), ")");
}

// The header of one file, or nullopt if it is a DICOM object without pixel data (a DICOMDIR, a
// report); an error if it is not DICOM at all or cannot be parsed.
Result<std::optional<SliceHeader>> readHeader(const std::string& path) {
    DcmFileFormat ff;
    const OFCondition c = ff.loadFile(path.c_str(), EXS_Unknown, EGL_noChange, kHeaderReadLength);
    if (c.bad()) return unreadable(path, c);
    DcmDataset* ds = ff.getDataset();
    const std::string sop = str(ff.getMetaInfo(), DCM_MediaStorageSOPClassUID);
    if (sop == UID_MediaStorageDirectoryStorage || !ds->tagExists(DCM_PixelData))
        return std::optional<SliceHeader>();
    SliceHeader h;
    h.file = path;
    std::error_code ec;
    h.fileBytes = fs::file_size(path, ec);
    h.series = str(ds, DCM_SeriesInstanceUID);
    h.seriesNumber = str(ds, DCM_SeriesNumber);
    h.description = str(ds, DCM_SeriesDescription);
    h.xferId = ds->getOriginalXfer();
    h.xfer = DcmXfer(h.xferId).getXferName();
    h.rows = u16(ds, DCM_Rows, 0);
    h.cols = u16(ds, DCM_Columns, 0);
    h.bitsAllocated = u16(ds, DCM_BitsAllocated, 0);
    h.bitsStored = u16(ds, DCM_BitsStored, h.bitsAllocated);
    h.highBit = u16(ds, DCM_HighBit, uint16_t(h.bitsStored > 0 ? h.bitsStored - 1 : 0));
    h.signedPixels = u16(ds, DCM_PixelRepresentation, 0);
    h.samples = u16(ds, DCM_SamplesPerPixel, 1);
    Sint32 frames = 1;
    if (ds->findAndGetSint32(DCM_NumberOfFrames, frames).good()) h.frames = frames;
    h.photometric = str(ds, DCM_PhotometricInterpretation);
    h.hasPosition = true;
    for (unsigned long i = 0; i < 3; ++i) {
        const auto v = f64(ds, DCM_ImagePositionPatient, i);
        h.hasPosition = h.hasPosition && v;
        h.position[i] = v.value_or(0);
    }
    std::array<double, 6> o{};
    h.hasOrientation = true;
    for (unsigned long i = 0; i < 6; ++i) {
        const auto v = f64(ds, DCM_ImageOrientationPatient, i);
        h.hasOrientation = h.hasOrientation && v;
        o[i] = v.value_or(0);
    }
    if (h.hasOrientation) h.orientation = o;
    const auto sy = f64(ds, DCM_PixelSpacing, 0), sx = f64(ds, DCM_PixelSpacing, 1);
    h.hasSpacing = sy && sx;
    if (h.hasSpacing) h.pixelSpacing = {*sy, *sx};
    // US or SS by PixelRepresentation; an implicit-VR file may come back as US.
    auto pixelValue = [&](const DcmTagKey& tag) -> std::optional<int64_t> {
        long v = 0;
        if (ds->findAndGetLongInt(tag, v).bad()) return std::nullopt;
        const long half = h.bitsAllocated == 8 ? 128 : 32768;
        if (h.signedPixels && v >= half && v < 2 * half) v -= 2 * half;
        return int64_t(v);
    };
    h.smallest = pixelValue(DCM_SmallestImagePixelValue);
    h.largest = pixelValue(DCM_LargestImagePixelValue);
    h.slope = f64(ds, DCM_RescaleSlope).value_or(1.0);
    h.intercept = f64(ds, DCM_RescaleIntercept).value_or(0.0);
    return std::optional<SliceHeader>(std::move(h));
}

// The image files a DICOMDIR references (IMAGE records' ReferencedFileID, relative to the
// DICOMDIR's folder). Read as a plain dataset: DcmDicomDir would write a "modified" DICOMDIR
// back to disk from its destructor.
Result<std::vector<std::string>> dicomdirFiles(const std::string& path) {
    DcmFileFormat ff;
    const OFCondition c = ff.loadFile(path.c_str());
    if (c.bad()) return unreadable(path, c);
    DcmSequenceOfItems* records = nullptr;
    if (ff.getDataset()->findAndGetSequence(DCM_DirectoryRecordSequence, records).bad() || !records)
        return fail(path, ": a DICOMDIR without a DirectoryRecordSequence");
    const fs::path base = fs::path(path).parent_path();
    std::vector<std::string> files;
    for (unsigned long i = 0; i < records->card(); ++i) {
        DcmItem* rec = records->getItem(i);
        if (str(rec, DCM_DirectoryRecordType) != "IMAGE") continue;
        std::string id = str(rec, DCM_ReferencedFileID);
        if (id.empty()) continue;
        std::replace(id.begin(), id.end(), '\\', '/');
        fs::path f = base / id;
        std::error_code ec;
        if (!fs::exists(f, ec)) {
            // Media mounted with lower-case names (ISO 9660 without Rock Ridge on Linux).
            const fs::path lowered = base / text::lower(id);
            if (!fs::exists(lowered, ec))
                return fail(path, ": references ", f.string(), ", which does not exist");
            f = lowered;
        }
        files.push_back(f.string());
    }
    if (files.empty()) return fail(path, ": the DICOMDIR references no IMAGE records");
    return files;
}

std::array<double, 3> normalOf(const std::array<double, 6>& o) {
    return {o[1] * o[5] - o[2] * o[4], o[2] * o[3] - o[0] * o[5], o[0] * o[4] - o[1] * o[3]};
}

double dot(const std::array<double, 3>& a, const double* b) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

struct Series {
    std::vector<SliceHeader> slices;  // in z order
    SampleType type = SampleType::kInt16;
    bool integral = true;
    // The type was chosen from every slice's Smallest/LargestImagePixelValue: hold them to it.
    bool declaredRange = false;
};

void putSample(uint8_t* out, SampleType t, int64_t v) {
    switch (t) {
        case SampleType::kUint8: *out = uint8_t(v); break;
        case SampleType::kUint16: {
            const uint16_t s = uint16_t(v);
            std::memcpy(out, &s, 2);
            break;
        }
        case SampleType::kInt16: {
            const int16_t s = int16_t(v);
            std::memcpy(out, &s, 2);
            break;
        }
        default: {
            const int32_t s = int32_t(v);
            std::memcpy(out, &s, 4);
            break;
        }
    }
}

// Decodes slice after slice (in z order) into one plane of the series' sample type.
class DicomDecoder final : public PlaneByteSource {
public:
    explicit DicomDecoder(std::shared_ptr<const Series> s)
        : PlaneByteSource(s->slices.size()), s_(std::move(s)) {}

private:
    Status decodePlane(size_t i) override { return decode(s_->slices[i]); }
    Status decode(const SliceHeader& h) {
        DcmFileFormat ff;
        OFCondition c = ff.loadFile(h.file.c_str());
        if (c.bad()) return unreadable(h.file, c);
        DcmDataset* ds = ff.getDataset();
        c = ds->chooseRepresentation(EXS_LittleEndianExplicit, nullptr);
        if (c.bad() || !ds->canWriteXfer(EXS_LittleEndianExplicit))
            return fail(h.file, ": cannot decode the pixel data (transfer syntax ", h.xfer,
                        "): ", c.bad() ? c.text() : "no decoder for it");
        DcmElement* e = nullptr;
        const Uint8* bytes = nullptr;
        if (ds->findAndGetElement(DCM_PixelData, e).bad() || !e)
            return fail(h.file, ": no pixel data");
        // OW data is held in host (little-endian) order, so its words read as the file's bytes.
        static_assert(std::endian::native == std::endian::little);
        if (e->getVR() == EVR_OW) {
            Uint16* w = nullptr;
            c = e->getUint16Array(w);
            bytes = reinterpret_cast<const Uint8*>(w);
        } else {
            Uint8* b = nullptr;
            c = e->getUint8Array(b);
            bytes = b;
        }
        const uint64_t count = uint64_t(h.rows) * h.cols;
        const uint64_t bps = h.bitsAllocated / 8;
        if (c.bad() || !bytes || e->getLength() < count * bps)
            return fail(h.file, ": pixel data holds ", e->getLength(), " bytes, but ", h.cols,
                        " x ", h.rows, " pixels of ", h.bitsAllocated, " bits need ", count * bps);
        input_ += h.fileBytes;
        const size_t ss = sampleSize(s_->type);
        plane_.resize(count * ss);
        const int shift = h.highBit + 1 - h.bitsStored;
        const uint32_t mask = h.bitsStored >= 32 ? 0xffffffffu : (1u << h.bitsStored) - 1;
        const uint32_t sign = 1u << (h.bitsStored - 1);
        const auto slope = int64_t(h.slope), intercept = int64_t(h.intercept);
        // The common case, all bits stored and no rescale into a type of the same width and
        // signedness: the pixels are the plane as they are.
        const bool sameType = (s_->type == SampleType::kUint8 && bps == 1 && !h.signedPixels) ||
                              (s_->type == SampleType::kUint16 && bps == 2 && !h.signedPixels) ||
                              (s_->type == SampleType::kInt16 && bps == 2 && h.signedPixels);
        if (sameType && h.bitsStored == 8 * bps && s_->integral && slope == 1 && intercept == 0 &&
            !s_->declaredRange) {
            std::memcpy(plane_.data(), bytes, count * bps);
            return {};
        }
        for (uint64_t i = 0; i < count; ++i) {
            uint32_t raw;
            if (bps == 2) {
                uint16_t w;
                std::memcpy(&w, bytes + 2 * i, 2);
                raw = w;
            } else {
                raw = bytes[i];
            }
            raw = (raw >> shift) & mask;
            const int64_t stored = h.signedPixels && (raw & sign)
                                       ? int64_t(raw) - int64_t(mask) - 1
                                       : int64_t(raw);
            if (s_->declaredRange && (stored < *h.smallest || stored > *h.largest))
                return fail(h.file, ": pixel (", i % h.cols, ", ", i / h.cols, ") is ", stored,
                            ", outside the slice's SmallestImagePixelValue..",
                            "LargestImagePixelValue ", *h.smallest, "..", *h.largest,
                            " (the stored type was chosen from them)");
            uint8_t* out = plane_.data() + i * ss;
            if (s_->integral) {
                putSample(out, s_->type, stored * slope + intercept);
            } else {
                const float f = float(double(stored) * h.slope + h.intercept);
                std::memcpy(out, &f, 4);
            }
        }
        return {};
    }

    std::shared_ptr<const Series> s_;
};

// The series' files: a directory's regular non-hidden files (a DICOMDIR in it is used instead
// when present), or a DICOMDIR's references. *via names the DICOMDIR used, if any.
Result<std::vector<std::string>> seriesFiles(const std::string& path, std::string* via) {
    std::error_code ec;
    if (fs::is_regular_file(path, ec)) {
        if (text::lower(nameOf(path)) == "dicomdir") {
            *via = path;
            return dicomdirFiles(path);
        }
        return fail(path, ": a DICOM series is read from a directory of slices or a DICOMDIR, "
                          "not from one file");
    }
    if (!fs::is_directory(path, ec)) return fail(path, ": no such directory");
    std::vector<std::string> files;
    for (fs::directory_iterator it(path, ec), end; !ec && it != end; it.increment(ec)) {
        const std::string name = nameOf(it->path().string());
        if (name.empty() || name[0] == '.' || !it->is_regular_file(ec)) continue;
        if (text::lower(name) == "dicomdir") {
            *via = it->path().string();
            return dicomdirFiles(*via);
        }
        files.push_back(it->path().string());
    }
    if (ec) return fail(path, ": cannot list the directory: ", ec.message());
    if (files.empty())
        return fail(path, ": no files in the directory (subdirectories are not searched: pass "
                          "the series' own directory, or a DICOMDIR)");
    std::sort(files.begin(), files.end());
    return files;
}

std::string seriesLabel(const std::vector<SliceHeader>& v) {
    const SliceHeader& h = v[0];
    std::string s = "series " + (h.series.empty() ? std::string("(no SeriesInstanceUID)")
                                                  : h.series);
    if (!h.seriesNumber.empty()) s += " number " + h.seriesNumber;
    if (!h.description.empty()) s += " '" + h.description + "'";
    return s + " (" + std::to_string(v.size()) + " files, e.g. " + nameOf(h.file) + ")";
}

// Every slice has the first one's geometry and pixel format, and a usable rescale.
Status checkSlices(const std::vector<SliceHeader>& sl) {
    const SliceHeader& f0 = sl[0];
    for (const SliceHeader& h : sl) {
        if (h.samples != 1 || (h.photometric != "MONOCHROME1" && h.photometric != "MONOCHROME2"))
            return fail(h.file, ": ", h.samples, " samples per pixel, photometric '", h.photometric,
                        "'; only grey-scale (MONOCHROME1/2) slices are read");
        // Found now rather than while streaming: a syntax no registered codec decodes.
        if (DcmXfer(h.xferId).isEncapsulated() &&
            !DcmCodecList::canChangeCoding(h.xferId, EXS_LittleEndianExplicit))
            return fail(h.file, ": transfer syntax ", h.xfer, ", which DCMTK cannot decode here",
                        " (no codec; JPEG 2000 is not in DCMTK's free toolkit)");
        if (h.frames != 1)
            return fail(h.file, ": ", h.frames, " frames; only single-frame slices are read");
        if (h.bitsAllocated != 8 && h.bitsAllocated != 16)
            return fail(h.file, ": BitsAllocated ", h.bitsAllocated, "; 8 or 16 are read");
        if (h.bitsStored == 0 || h.bitsStored > h.bitsAllocated || h.highBit >= h.bitsAllocated ||
            h.highBit + 1 < h.bitsStored)
            return fail(h.file, ": BitsStored ", h.bitsStored, " / HighBit ", h.highBit,
                        " do not fit BitsAllocated ", h.bitsAllocated);
        if (h.rows == 0 || h.cols == 0) return fail(h.file, ": Rows or Columns missing or 0");
        if (h.rows != f0.rows || h.cols != f0.cols || h.bitsAllocated != f0.bitsAllocated ||
            h.bitsStored != f0.bitsStored || h.signedPixels != f0.signedPixels)
            return fail(h.file, ": ", h.cols, " x ", h.rows, " pixels of ", h.bitsStored, "/",
                        h.bitsAllocated, h.signedPixels ? " signed" : " unsigned", " bits, but ",
                        nameOf(f0.file), " is ", f0.cols, " x ", f0.rows, " of ", f0.bitsStored,
                        "/", f0.bitsAllocated, f0.signedPixels ? " signed" : " unsigned",
                        " bits; every slice of a series must match");
        if (sl.size() > 1 && !h.hasPosition)
            return fail(h.file, ": no ImagePositionPatient; the slices cannot be ordered");
        for (size_t i = 0; i < 6; ++i)
            if (std::fabs(h.orientation[i] - f0.orientation[i]) > 1e-4)
                return fail(h.file, ": ImageOrientationPatient differs from ", nameOf(f0.file),
                            "'s; the slices are not one stack");
        if (h.hasSpacing != f0.hasSpacing ||
            std::fabs(h.pixelSpacing[0] - f0.pixelSpacing[0]) > 1e-6 * f0.pixelSpacing[0] ||
            std::fabs(h.pixelSpacing[1] - f0.pixelSpacing[1]) > 1e-6 * f0.pixelSpacing[1])
            return fail(h.file, ": PixelSpacing differs from ", nameOf(f0.file), "'s");
        if (h.hasSpacing && !(h.pixelSpacing[0] > 0 && h.pixelSpacing[1] > 0 &&
                              std::isfinite(h.pixelSpacing[0]) && std::isfinite(h.pixelSpacing[1])))
            return fail(h.file, ": PixelSpacing ", num(h.pixelSpacing[0]), "\\",
                        num(h.pixelSpacing[1]));
        if (!std::isfinite(h.slope) || !std::isfinite(h.intercept) || h.slope == 0)
            return fail(h.file, ": RescaleSlope ", num(h.slope), " / RescaleIntercept ",
                        num(h.intercept),
                        " cannot be applied");
    }
    return {};
}

// ImageOrientationPatient must be two unit vectors at right angles (PS3.3 C.7.6.2.1.1). Files
// round them to a few decimals, so lengths within 1% of 1 and a cosine below 10⁻³ (0.06°) pass;
// a sheared or scaled pair would place the voxels wrongly and is refused, not orthogonalised.
Status checkOrientation(const SliceHeader& h) {
    const auto& o = h.orientation;
    const std::string v = num(o[0]) + "\\" + num(o[1]) + "\\" + num(o[2]) + "\\" + num(o[3]) +
                          "\\" + num(o[4]) + "\\" + num(o[5]);
    for (double x : o)
        if (!std::isfinite(x))
            return fail(h.file, ": ImageOrientationPatient ", v, " is not finite");
    const std::array<double, 3> row{o[0], o[1], o[2]}, col{o[3], o[4], o[5]};
    const double rl = std::sqrt(dot(row, row.data())), cl = std::sqrt(dot(col, col.data()));
    if (std::fabs(rl - 1) > 1e-2 || std::fabs(cl - 1) > 1e-2)
        return fail(h.file, ": ImageOrientationPatient ", v, ": the row and column directions "
                    "have lengths ", num(rl), " and ", num(cl), "; they must be unit vectors");
    const double cosine = dot(row, col.data()) / (rl * cl);
    if (std::fabs(cosine) > 1e-3)
        return fail(h.file, ": ImageOrientationPatient ", v, ": the row and column directions "
                    "are not orthogonal (", num(std::acos(std::clamp(cosine, -1.0, 1.0)) * 180 /
                    M_PI), " degrees apart)");
    return {};
}

// Sorts the slices along the normal; returns the slice step (> 0), refusing uneven steps.
Result<double> orderSlices(const std::string& dir, std::vector<SliceHeader>& sl) {
    const SliceHeader& f0 = sl[0];
    VMDSM_TRY(checkOrientation(f0));
    const auto n = normalOf(f0.orientation);
    for (SliceHeader& h : sl) h.along = dot(n, h.position.data());
    std::sort(sl.begin(), sl.end(),
              [](const SliceHeader& a, const SliceHeader& b) { return a.along < b.along; });
    if (sl.size() == 1) return 1.0;
    // A stack whose positions drift across the plane (gantry tilt) is sheared, not a grid.
    const std::array<double, 3> row{f0.orientation[0], f0.orientation[1], f0.orientation[2]};
    const std::array<double, 3> col{f0.orientation[3], f0.orientation[4], f0.orientation[5]};
    const SliceHeader& a = sl.front();
    for (const SliceHeader& h : sl) {
        const double d[3] = {h.position[0] - a.position[0], h.position[1] - a.position[1],
                             h.position[2] - a.position[2]};
        const double dx = dot(row, d), dy = dot(col, d);
        if (std::fabs(dx) > 1e-3 * f0.pixelSpacing[1] + 1e-3 ||
            std::fabs(dy) > 1e-3 * f0.pixelSpacing[0] + 1e-3)
            return fail(h.file, ": ImagePositionPatient is offset by (", num(dx), ", ", num(dy),
                        ") within the slice plane from ", nameOf(a.file),
                        "'s; a sheared stack (gantry tilt?) is not read");
    }
    // The median step: a missing slice then shows as the one step that is off.
    std::vector<double> steps;
    for (size_t i = 1; i < sl.size(); ++i) steps.push_back(sl[i].along - sl[i - 1].along);
    std::vector<double> sorted = steps;
    std::nth_element(sorted.begin(), sorted.begin() + long(sorted.size() / 2), sorted.end());
    const double dz = sorted[sorted.size() / 2];
    for (size_t i = 1; i < sl.size(); ++i) {
        const double d = steps[i - 1];
        if (d <= 1e-6 * std::max(1.0, dz))
            return fail(sl[i].file, ": at the same position as ", nameOf(sl[i - 1].file), " (",
                        num(sl[i].along), " along the slice normal); a duplicated slice?");
        if (std::fabs(d - dz) > 1e-2 * dz + 1e-4)
            return fail(dir, ": uneven slice spacing: ", nameOf(sl[i - 1].file), " and ",
                        nameOf(sl[i].file), " are ", num(d), " apart, the other slices ", num(dz),
                        " (a missing slice?); uneven series are not resampled");
    }
    return dz;
}

}  // namespace

Result<ImportSource> importDicom(const std::string& path, const std::string& seriesChoice) {
    setUpDcmtk();
    std::string via;
    auto files = seriesFiles(path, &via);
    if (!files) return files.error();
    std::map<std::string, std::vector<SliceHeader>> bySeries;
    uint64_t skipped = 0;
    for (const std::string& f : *files) {
        auto h = readHeader(f);
        if (!h) return h.error();
        if (!*h) {
            ++skipped;
            continue;
        }
        bySeries[(*h)->series].push_back(std::move(**h));
    }
    if (bySeries.empty())
        return fail(path, ": no DICOM image files (", files->size(), " files read, none with "
                          "pixel data)");
    if (!seriesChoice.empty()) {
        for (auto it = bySeries.begin(); it != bySeries.end();)
            if (it->first != seriesChoice && it->second[0].seriesNumber != seriesChoice)
                it = bySeries.erase(it);
            else
                ++it;
        if (bySeries.empty())
            return fail(path, ": no series with SeriesInstanceUID or SeriesNumber ", seriesChoice);
    }
    if (bySeries.size() > 1) {
        std::string list;
        for (auto& [uid, v] : bySeries) list += (list.empty() ? "" : " and ") + seriesLabel(v);
        return fail(path, ": holds ", bySeries.size(), " series: ", list,
                    "; choose one with --array UID (or SeriesNumber) or put each series in its "
                    "own directory");
    }
    auto series = std::make_shared<Series>();
    series->slices = std::move(bySeries.begin()->second);
    auto& sl = series->slices;
    VMDSM_TRY(checkSlices(sl));
    auto dz = orderSlices(path, sl);
    if (!dz) return dz.error();
    const SliceHeader& f0 = sl[0];

    // The value type after rescaling, from the range BitsStored allows. Where that needs 32 bits
    // (16 bits stored with an intercept), every slice's Smallest/LargestImagePixelValue, if all
    // have them, may narrow it to 16; the decoder then holds each pixel to them. Not used
    // otherwise, so a wrong optional tag can only fail an import that it made smaller.
    const double bitsMax = f0.signedPixels ? std::ldexp(1.0, f0.bitsStored - 1) - 1
                                           : std::ldexp(1.0, f0.bitsStored) - 1;
    const double bitsMin = f0.signedPixels ? -std::ldexp(1.0, f0.bitsStored - 1) : 0;
    bool identity = true;
    for (const SliceHeader& h : sl)
        if (h.slope != 1 || h.intercept != 0) identity = false;
    auto choose = [&](bool declared, double* lo, double* hi) {
        bool integral = true;
        *lo = std::numeric_limits<double>::max();
        *hi = -*lo;
        for (const SliceHeader& h : sl) {
            const double rmin = declared ? double(*h.smallest) : bitsMin;
            const double rmax = declared ? double(*h.largest) : bitsMax;
            if (h.slope != std::floor(h.slope) || h.intercept != std::floor(h.intercept) ||
                std::fabs(h.slope) > 1e6 || std::fabs(h.intercept) > 1e9)
                integral = false;
            *lo = std::min({*lo, rmin * h.slope + h.intercept, rmax * h.slope + h.intercept});
            *hi = std::max({*hi, rmin * h.slope + h.intercept, rmax * h.slope + h.intercept});
        }
        if (!integral) return SampleType::kFloat32;
        if (*lo >= 0 && *hi <= 255) return SampleType::kUint8;
        if (*lo >= 0 && *hi <= 65535) return SampleType::kUint16;
        if (*lo >= -32768 && *hi <= 32767) return SampleType::kInt16;
        if (*lo >= -2147483648.0 && *hi <= 2147483647.0) return SampleType::kInt32;
        return SampleType::kFloat32;
    };
    double lo = 0, hi = 0;
    series->type = choose(false, &lo, &hi);
    const bool allDeclared = std::all_of(sl.begin(), sl.end(), [&](const SliceHeader& h) {
        return h.smallest && h.largest && *h.smallest <= *h.largest &&
               double(*h.smallest) >= bitsMin && double(*h.largest) <= bitsMax;
    });
    if (series->type == SampleType::kInt32 && allDeclared) {
        double dlo = 0, dhi = 0;
        const SampleType t = choose(true, &dlo, &dhi);
        if (sampleSize(t) <= 2) {
            series->type = t;
            series->declaredRange = true;
            lo = dlo;
            hi = dhi;
        }
    }
    series->integral = series->type != SampleType::kFloat32;
    ImportSource s;
    char range[128];
    std::snprintf(range, sizeof range, "[%.10g, %.10g]", lo, hi);
    const std::string typeName(sampleTypeName(series->type));
    s.notes.push_back(
        identity ? "RescaleSlope 1, RescaleIntercept 0: stored values as in the file (" + typeName +
                       ")"
        : series->integral
            ? "RescaleSlope/RescaleIntercept applied; integral, values in " + std::string(range) +
                  (series->declaredRange ? " (from Smallest/LargestImagePixelValue)"
                                         : " (the range BitsStored allows)") +
                  ", so " + typeName
            : "RescaleSlope/RescaleIntercept applied; not integral, so float32");
    s.format = "dicom";
    s.headerPath = via.empty() ? path : via;
    s.dataPath = f0.file;
    s.dims = {f0.cols, f0.rows, sl.size()};
    s.sampleType = series->type;
    s.byteOrder = ByteOrder::kLittle;
    s.spacing = {f0.hasSpacing ? f0.pixelSpacing[1] : 1.0, f0.hasSpacing ? f0.pixelSpacing[0] : 1.0,
                 *dz};
    if (!f0.hasSpacing) s.notes.push_back("no PixelSpacing: x and y spacing 1");
    if (sl.size() == 1) s.notes.push_back("one slice: z spacing 1");
    if (!via.empty()) s.notes.push_back("files from " + via);
    if (skipped)
        s.notes.push_back(std::to_string(skipped) + " DICOM files without pixel data skipped");
    if (f0.photometric == "MONOCHROME1")
        s.notes.push_back("MONOCHROME1: values stored as in the file (not inverted)");
    s.notes.push_back("z-slices ordered by ImagePositionPatient along the slice normal");
    if (f0.hasOrientation) {
        // DICOM's patient coordinates are LPS. Pixel (column i, row j) of a slice is at
        // ImagePositionPatient + i·Δc·row direction + j·Δr·column direction (PS3.3 C.7.6.2.1.1),
        // and the sorted slices step along the normal by the slice spacing.
        std::array<double, 3> row{f0.orientation[0], f0.orientation[1], f0.orientation[2]};
        std::array<double, 3> col{f0.orientation[3], f0.orientation[4], f0.orientation[5]};
        const double rl = std::sqrt(dot(row, row.data())), cl = std::sqrt(dot(col, col.data()));
        for (double& v : row) v /= rl;
        for (double& v : col) v /= cl;
        const auto n = normalOf(f0.orientation);
        const double nl = std::sqrt(dot(n, n.data()));
        const std::array<std::array<double, 3>, 3> cols{
            {{row[0] * s.spacing[0], row[1] * s.spacing[0], row[2] * s.spacing[0]},
             {col[0] * s.spacing[1], col[1] * s.spacing[1], col[2] * s.spacing[1]},
             {n[0] / nl * s.spacing[2], n[1] / nl * s.spacing[2], n[2] / nl * s.spacing[2]}}};
        const WorldTransform t = WorldTransform::fromColumns(
            cols, f0.hasPosition ? f0.position : std::array<double, 3>{0, 0, 0}, "LPS");
        VMDSM_TRY(t.check(f0.file +
                          ": ImageOrientationPatient/ImagePositionPatient/PixelSpacing"));
        s.indexToWorld = t;
        s.spacing = t.spacing();
        s.notes.push_back(std::string("orientation from ImageOrientationPatient and the first "
                                      "slice's ImagePositionPatient (LPS)") +
                          (f0.hasPosition ? "" : "; no ImagePositionPatient: origin 0"));
    } else {
        s.notes.push_back("no ImageOrientationPatient: no orientation");
    }
    if (!identity) {
        bool same = true;
        for (const SliceHeader& h : sl)
            if (h.slope != f0.slope || h.intercept != f0.intercept) same = false;
        s.valueScale = ValueScale{f0.slope, f0.intercept, "DICOM RescaleSlope/RescaleIntercept",
                                  !same};
    }
    std::map<std::string, size_t> xfers;
    for (const SliceHeader& h : sl) ++xfers[h.xfer];
    std::string xferList;
    for (auto& [x, k] : xfers) xferList += (xferList.empty() ? "" : ", ") + x;
    s.notes.push_back("transfer syntax: " + xferList);
    s.codec = "DCMTK, " + seriesLabel(sl) + ", " + std::to_string(sl.size()) + " slices";
    // DCMTK holds the file's pixel data and its decoded copy; we hold one output plane.
    const uint64_t plane = uint64_t(f0.rows) * f0.cols;
    s.decoderBytes = plane * (2 * uint64_t(f0.bitsAllocated / 8) + sampleSize(series->type)) +
                     (uint64_t(8) << 20);
    s.decoder = [series]() -> Result<std::unique_ptr<ByteSource>> {
        return std::unique_ptr<ByteSource>(std::make_unique<DicomDecoder>(series));
    };
    VMDSM_TRY(validateSource(s));
    return s;
}

}  // namespace vmdsm::volume
