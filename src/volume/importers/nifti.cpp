// NIfTI-1: .nii, .nii.gz and .hdr/.img pairs (importers.h). Reference: the NIfTI-1 header
// nifti1.h (nifti.nimh.nih.gov/pub/dist/src/niftilib/nifti1.h).
#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>

#include "volume/importers/importers.h"
#include "volume/importers/text_fields.h"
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
    const float slope = r.get<float>(112), inter = r.get<float>(116);
    {
        char buf[160];
        std::snprintf(buf, sizeof buf,
                      "NIfTI scl_slope = %g, scl_inter = %g not applied: stored values are the "
                      "file's raw values",
                      double(slope), double(inter));
        s.notes.push_back(buf);
        if (slope != 0 && !(slope == 1 && inter == 0)) s.warnings.push_back(buf);
    }
    const int qform = r.get<int16_t>(252), sform = r.get<int16_t>(254);
    if (qform > 0 || sform > 0)
        s.notes.push_back("NIfTI qform/sform orientation not applied: voxel axes i, j, k are "
                          "stored as x, y, z");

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
    return s;
}

}  // namespace vmdsm::volume
