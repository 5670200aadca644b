// NIfTI-1: .nii, .nii.gz and .hdr/.img pairs (importers.h). Reference: the NIfTI-1 header
// nifti1.h (nifti.nimh.nih.gov/pub/dist/src/niftilib/nifti1.h).
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "volume/importers/importers.h"
#include "volume/importers/text_fields.h"
#include "volume/importers/value_scale.h"
#include "volume/importers/voxel_stream.h"

namespace vmdsm::volume {

namespace {

struct Reader {
    const std::string& b;
    bool swap;
    template <typename T>
    T get(size_t off) const {
        T v;
        std::memcpy(&v, b.data() + off, sizeof(T));
        if (swap) {
            if constexpr (sizeof(T) == 2) {
                uint16_t u;
                std::memcpy(&u, &v, 2);
                u = __builtin_bswap16(u);
                std::memcpy(&v, &u, 2);
            } else if constexpr (sizeof(T) == 4) {
                uint32_t u;
                std::memcpy(&u, &v, 4);
                u = __builtin_bswap32(u);
                std::memcpy(&v, &u, 4);
            }
        }
        return v;
    }
};

const char* datatypeName(int dt) {
    switch (dt) {
        case 1: return "binary (1 bit)";
        case 32: return "complex64";
        case 128: return "RGB24";
        case 1024: return "int64";
        case 1280: return "uint64";
        case 1536: return "float128";
        case 1792: return "complex128";
        case 2048: return "complex256";
        case 2304: return "RGBA32";
        default: return "unknown";
    }
}

std::string num(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.9g", v);
    return buf;
}

const char* xformName(int code) {
    switch (code) {
        case 1: return "scanner anatomical";
        case 2: return "aligned anatomical";
        case 3: return "Talairach";
        case 4: return "MNI 152";
        case 5: return "template";
        default: return "unknown code";
    }
}

// The index-to-world transform, as the NIfTI-1 header defines it (nifti1.h, "ORIENTATION AND
// LOCATION IN SPACE"), with the precedence of current ITK (so 3D Slicer) and nibabel: method 3
// (the sform, srow_x/y/z) when sform_code > 0, else method 2 (the qform: quaternion, qoffset,
// pixdim and qfac) when qform_code > 0, else method 1 (pixdim only: no orientation, and no
// transform is set). NIfTI's world is RAS (+x right, +y anterior); the result is LPS, so rows x
// and y are negated.
Status niftiOrientation(const std::string& path, const Reader& r, ImportSource& s) {
    const int qform = r.get<int16_t>(252), sform = r.get<int16_t>(254);
    std::array<std::array<double, 4>, 3> ras{};
    std::string what;
    if (sform > 0) {
        what = path + ": NIfTI sform (srow_x/y/z, sform_code " + std::to_string(sform) + ")";
        for (int row = 0; row < 3; ++row)
            for (int c = 0; c < 4; ++c) ras[row][c] = r.get<float>(size_t(280 + 16 * row + 4 * c));
        s.notes.push_back("NIfTI orientation from the sform (sform_code " + std::to_string(sform) +
                          ", " + xformName(sform) + ")" +
                          (qform > 0 ? "; the qform (qform_code " + std::to_string(qform) +
                                           ") is not used"
                                     : std::string()));
    } else if (qform > 0) {
        what = path + ": NIfTI qform (qform_code " + std::to_string(qform) + ")";
        const double b = r.get<float>(256), c = r.get<float>(260), d = r.get<float>(264);
        if (!std::isfinite(b) || !std::isfinite(c) || !std::isfinite(d))
            return fail(what, ": quatern_b/c/d = ", num(b), " ", num(c), " ", num(d),
                        " is not finite");
        double bcd = b * b + c * c + d * d;
        if (bcd > 1 + 1e-5)
            return fail(what, ": quaternion out of range: quatern_b² + quatern_c² + "
                              "quatern_d² = ",
                        num(bcd), " exceeds 1 (", num(b), " ", num(c), " ", num(d),
                        " is not a unit quaternion's b, c, d)");
        double a = 1 - bcd, qb = b, qc = c, qd = d;
        if (a < 1e-7) {  // as niftilib: a 180° rotation stored with float rounding
            const double n = std::sqrt(bcd);
            qb /= n, qc /= n, qd /= n;
            a = 0;
        } else {
            a = std::sqrt(a);
        }
        const double R[3][3] = {
            {a * a + qb * qb - qc * qc - qd * qd, 2 * (qb * qc - a * qd), 2 * (qb * qd + a * qc)},
            {2 * (qb * qc + a * qd), a * a + qc * qc - qb * qb - qd * qd, 2 * (qc * qd - a * qb)},
            {2 * (qb * qd - a * qc), 2 * (qc * qd + a * qb), a * a + qd * qd - qc * qc - qb * qb}};
        const float qfacRaw = r.get<float>(76);
        const double qfac = qfacRaw < 0 ? -1.0 : 1.0;
        double step[3];
        for (int i = 0; i < 3; ++i) {
            const double p = r.get<float>(size_t(80 + 4 * i));
            if (!(p > 0) || !std::isfinite(p))
                return fail(what, ": pixdim[", i + 1, "] = ", num(p),
                            ": the qform needs a positive voxel size (zero or negative spacing)");
            step[i] = p;
        }
        step[2] *= qfac;
        for (int row = 0; row < 3; ++row) {
            for (int col = 0; col < 3; ++col) ras[row][col] = R[row][col] * step[col];
            ras[row][3] = r.get<float>(size_t(268 + 4 * row));
        }
        s.notes.push_back("NIfTI orientation from the qform (qform_code " + std::to_string(qform) +
                          ", " + xformName(qform) + ", qfac " + num(qfac) + ")");
    } else {
        s.notes.push_back("NIfTI qform_code and sform_code are 0: no orientation (spacing from "
                          "pixdim only)");
        return {};
    }
    WorldTransform t;
    for (int row = 0; row < 3; ++row)
        for (int c = 0; c < 4; ++c)  // 0.0 − v: no −0
            t.m[row][c] = row < 2 ? 0.0 - ras[row][c] : ras[row][c];
    t.space = "LPS";
    VMDSM_TRY(t.check(what));
    s.indexToWorld = t;
    s.spacing = t.spacing();
    return {};
}

// scl_slope/scl_inter: applied when scl_slope is finite and non-zero (nifti1.h: "If the
// scl_slope field is nonzero, then each voxel value in the dataset should be scaled as
// y = scl_slope * x + scl_inter"); a slope of 0 or NaN means no scaling, as niftilib reads it.
Status niftiScaling(const std::string& path, const Reader& r, ImportSource& s) {
    const double slope = r.get<float>(112), inter = r.get<float>(116);
    if (slope == 0 || !std::isfinite(slope)) {
        s.notes.push_back("NIfTI scl_slope = " + num(slope) + ": no value scaling");
        return {};
    }
    if (!std::isfinite(inter))
        return fail(path, ": NIfTI scl_inter = ", num(inter), " is not finite (scl_slope = ",
                    num(slope), ")");
    if (slope == 1 && inter == 0) {
        s.notes.push_back("NIfTI scl_slope = 1, scl_inter = 0: values as stored");
        return {};
    }
    if (s.timesteps > 1) {  // each volume is sliced out of the raw data (volumeOf)
        const std::string m = "NIfTI scl_slope = " + num(slope) + ", scl_inter = " + num(inter) +
                              " not applied to a 4-D file: stored values are the file's raw values";
        s.notes.push_back(m);
        s.warnings.push_back(m);
        return {};
    }
    return applyValueScale(s, slope, inter, "NIfTI scl_slope/scl_inter");
}

}  // namespace

Result<ImportSource> importNifti(const std::string& path) {
    bool gz = false;
    auto head = readDecodedPrefix(path, 348, &gz);
    if (!head) return head.error();
    const std::string& b = *head;
    if (b.size() < 348)
        return fail(path, ": truncated: a NIfTI-1 header needs 348 bytes, the file has ", b.size(),
                    gz ? " (decompressed)" : "");
    int32_t sizeofHdr;
    std::memcpy(&sizeofHdr, b.data(), 4);
    bool swap = false;
    if (sizeofHdr == 348) {
        swap = false;
    } else if (int32_t(__builtin_bswap32(uint32_t(sizeofHdr))) == 348) {
        swap = true;
    } else if (sizeofHdr == 540 || int32_t(__builtin_bswap32(uint32_t(sizeofHdr))) == 540) {
        return fail(path, ": NIfTI-2 files are not supported (only NIfTI-1)");
    } else {
        return fail(path, ": not a NIfTI-1 file (sizeof_hdr = ", sizeofHdr, ", expected 348)");
    }
    const Reader r{b, swap};
    const std::string magic(b.data() + 344, 4);
    const bool single = magic == std::string("n+1\0", 4);
    const bool pair = magic == std::string("ni1\0", 4);
    if (!single && !pair)
        return fail(path, ": not a NIfTI-1 file (bad magic at byte 344; ANALYZE 7.5 is not "
                          "supported)");

    ImportSource s;
    s.format = "nifti";
    s.headerPath = path;
    s.byteOrder = swap == (std::endian::native == std::endian::little) ? ByteOrder::kBig
                                                                       : ByteOrder::kLittle;
    const int dim0 = r.get<int16_t>(40);
    if (dim0 < 1 || dim0 > 7)
        return fail(path, ": NIfTI dim[0] = ", dim0, " is invalid (1..7)");
    for (int i = 1; i <= 7; ++i) {
        const int d = r.get<int16_t>(40 + 2 * i);
        if (i > dim0) break;
        if (d < 1) return fail(path, ": NIfTI dim[", i, "] = ", d, " is invalid");
        if (i <= 3) {
            s.dims[i - 1] = uint64_t(d);
        } else if (i == 4) {
            s.timesteps = uint64_t(d);  // 4-D: a time series (vmdsm brick makes one)
        } else if (d != 1) {
            return fail(path, ": ", dim0, "-D NIfTI with dim[", i, "] = ", d,
                        " is not supported (only 3-D volumes and 4-D time series)");
        }
    }
    for (int i = dim0 + 1; i <= 3; ++i) s.dims[i - 1] = 1;

    const int datatype = r.get<int16_t>(70);
    const int bitpix = r.get<int16_t>(72);
    switch (datatype) {
        case 2: s.sampleType = SampleType::kUint8; break;
        case 4: s.sampleType = SampleType::kInt16; break;
        case 8: s.sampleType = SampleType::kInt32; break;
        case 16: s.sampleType = SampleType::kFloat32; break;
        case 64: s.sampleType = SampleType::kFloat64; break;
        case 256: s.sampleType = SampleType::kInt8; break;
        case 512: s.sampleType = SampleType::kUint16; break;
        case 768: s.sampleType = SampleType::kUint32; break;
        default:
            return fail(path, ": NIfTI datatype ", datatype, " (", datatypeName(datatype),
                        ") is not supported (supported: uint8, int8, uint16, int16, uint32, "
                        "int32, float32, float64)");
    }
    if (bitpix != int(8 * sampleSize(s.sampleType)))
        return fail(path, ": NIfTI bitpix = ", bitpix, " does not match datatype ", datatype, " (",
                    sampleTypeName(s.sampleType), ")");
    for (int a = 0; a < 3; ++a) {
        const float p = r.get<float>(80 + 4 * a);
        if (std::isfinite(p) && p != 0) {
            s.spacing[a] = std::fabs(p);
        } else {
            s.notes.push_back("NIfTI pixdim[" + std::to_string(a + 1) + "] = " +
                              std::to_string(p) + " is not usable: spacing 1");
        }
    }
    const float voxOffset = r.get<float>(108);
    // From 2^63 on a float does not convert to an offset (and no file is that large).
    if (!std::isfinite(voxOffset) || voxOffset < 0 || voxOffset >= 0x1p63f ||
        std::floor(voxOffset) != voxOffset)
        return fail(path, ": NIfTI vox_offset = ", voxOffset, " is invalid");
    if (single && voxOffset < 352)
        return fail(path, ": NIfTI vox_offset = ", voxOffset, " is below 352 (a .nii file's "
                          "data follows the 348-byte header and 4 extension bytes)");
    if (single) {
        s.dataPath = path;
        if (gz) {
            s.compression = Compression::kGzip;
            s.streamSkip = uint64_t(voxOffset);
        } else {
            s.fileOffset = uint64_t(voxOffset);
        }
    } else {
        // .hdr + .img (or .img.gz beside a .hdr or .hdr.gz).
        std::string stem = path;
        if (text::endsWith(stem, ".gz")) stem.resize(stem.size() - 3);
        if (!text::endsWith(stem, ".hdr"))
            return fail(path, ": NIfTI pair header (magic ni1) should be named .hdr");
        stem.resize(stem.size() - 4);
        std::error_code ec;
        if (std::filesystem::exists(stem + ".img", ec))
            s.dataPath = stem + ".img";
        else if (std::filesystem::exists(stem + ".img.gz", ec))
            s.dataPath = stem + ".img.gz";
        else
            return fail(path, ": NIfTI pair data file '", stem, ".img' does not exist");
        if (looksGzip(s.dataPath)) {
            s.compression = Compression::kGzip;
            s.streamSkip = uint64_t(voxOffset);
        } else {
            s.fileOffset = uint64_t(voxOffset);
        }
    }
    VMDSM_TRY(validateSource(s));
    VMDSM_TRY(niftiOrientation(path, r, s));
    VMDSM_TRY(niftiScaling(path, r, s));
    return s;
}

}  // namespace vmdsm::volume
