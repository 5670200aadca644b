#include "volume/importers/import_source.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>

#include "volume/importers/text_fields.h"

namespace vmdsm::volume {

size_t sampleSize(SampleType t) {
    switch (t) {
        case SampleType::kUint8:
        case SampleType::kInt8: return 1;
        case SampleType::kUint16:
        case SampleType::kInt16: return 2;
        case SampleType::kUint32:
        case SampleType::kInt32:
        case SampleType::kFloat32: return 4;
        case SampleType::kFloat64: return 8;
    }
    return 0;
}

std::string_view sampleTypeName(SampleType t) {
    switch (t) {
        case SampleType::kUint8: return "uint8";
        case SampleType::kInt8: return "int8";
        case SampleType::kUint16: return "uint16";
        case SampleType::kInt16: return "int16";
        case SampleType::kUint32: return "uint32";
        case SampleType::kInt32: return "int32";
        case SampleType::kFloat32: return "float32";
        case SampleType::kFloat64: return "float64";
    }
    return "unknown";
}

std::optional<SampleType> parseSampleType(std::string_view name) {
    const std::string s = text::lower(text::trim(name));
    if (s == "uint8" || s == "u8" || s == "uchar" || s == "unsigned char" || s == "uint8_t")
        return SampleType::kUint8;
    if (s == "int8" || s == "i8" || s == "char" || s == "signed char" || s == "int8_t")
        return SampleType::kInt8;
    if (s == "uint16" || s == "u16" || s == "ushort" || s == "unsigned short" ||
        s == "uint16_t")
        return SampleType::kUint16;
    if (s == "int16" || s == "i16" || s == "short" || s == "signed short" || s == "int16_t")
        return SampleType::kInt16;
    if (s == "uint32" || s == "u32" || s == "uint" || s == "unsigned int" || s == "uint32_t")
        return SampleType::kUint32;
    if (s == "int32" || s == "i32" || s == "int" || s == "signed int" || s == "int32_t")
        return SampleType::kInt32;
    if (s == "float32" || s == "f32" || s == "float") return SampleType::kFloat32;
    if (s == "float64" || s == "f64" || s == "double") return SampleType::kFloat64;
    return std::nullopt;
}

VoxelType storedType(SampleType t) {
    switch (t) {
        case SampleType::kUint8: return VoxelType::kUint8;
        case SampleType::kInt8:
        case SampleType::kInt16: return VoxelType::kInt16;
        case SampleType::kUint16: return VoxelType::kUint16;
        case SampleType::kUint32:
        case SampleType::kInt32:
        case SampleType::kFloat32:
        case SampleType::kFloat64: return VoxelType::kFloat32;
    }
    return VoxelType::kFloat32;
}

bool isFloatSample(SampleType t) { return t == SampleType::kFloat32 || t == SampleType::kFloat64; }

std::string_view byteOrderName(ByteOrder b) {
    return b == ByteOrder::kLittle ? "little-endian" : "big-endian";
}

nlohmann::json ImportSource::toJson() const {
    nlohmann::json j{
        {"format", format},
        {"header_path", headerPath},
        {"data_path", dataPath},
        {"dims", {dims[0], dims[1], dims[2]}},
        {"sample_type", std::string(sampleTypeName(sampleType))},
        {"stored_type", std::string(voxelTypeName(voxelType()))},
        {"byte_order", std::string(byteOrderName(byteOrder))},
        {"encoding", encoding == Encoding::kBinary ? "binary" : "ascii"},
        {"compression", compression == Compression::kNone ? "none" : "gzip/zlib"},
        {"file_offset", fileOffset},
        {"stream_skip", streamSkip},
        {"spacing", {spacing[0], spacing[1], spacing[2]}},
    };
    if (decoder) {
        j["encoding"] = "decoded";
        j["decoder"] = codec;
        j.erase("file_offset");
        j.erase("stream_skip");
        j.erase("compression");
    }
    if (indexToWorld) j["index_to_world"] = indexToWorld->toJson();
    if (valueScale) j["value_scale"] = valueScale->toJson();
    if (!notes.empty()) j["notes"] = notes;
    return j;
}

std::string ImportSource::describe() const {
    // Built with += (GCC 12 warns falsely about chains of std::string operator+).
    std::string s = format;
    s += ' ';
    s += std::to_string(dims[0]);
    s += 'x';
    s += std::to_string(dims[1]);
    s += 'x';
    s += std::to_string(dims[2]);
    s += ' ';
    s += sampleTypeName(sampleType);
    if (sampleSize(sampleType) > 1 && encoding == Encoding::kBinary && !decoder) {
        s += ' ';
        s += byteOrderName(byteOrder);
    }
    if (encoding == Encoding::kAscii) s += " ascii";
    if (compression == Compression::kGzip && !decoder) s += " compressed";
    if (decoder && !codec.empty()) {
        s += " (";
        s += codec;
        s += ')';
    }
    if (sampleTypeName(sampleType) != voxelTypeName(voxelType())) {
        s += " (stored as ";
        s += voxelTypeName(voxelType());
        s += ')';
    }
    return s;
}

Result<uint64_t> checkedVolumeBytes(const Dims3& d, uint64_t sampleBytes) {
    uint64_t xy = 0, xyz = 0, bytes = 0;
    if (__builtin_mul_overflow(d[0], d[1], &xy) || __builtin_mul_overflow(xy, d[2], &xyz) ||
        __builtin_mul_overflow(xyz, sampleBytes, &bytes))
        return fail("dims ", d[0], " x ", d[1], " x ", d[2], " overflow 64 bits when multiplied (x ",
                    sampleBytes, " bytes per voxel)");
    return bytes;
}

namespace {

// True if the two bytes at `offset` of `path` are the gzip magic (1f 8b): data the header calls
// uncompressed that is in fact gzip, the usual cause of a size mismatch.
bool gzipAt(const std::string& path, uint64_t offset) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return false;
    unsigned char m[2] = {0, 0};
    const bool gz = ::pread(fd, m, 2, off_t(offset)) == 2 && m[0] == 0x1f && m[1] == 0x8b;
    ::close(fd);
    return gz;
}

}  // namespace

Result<ImportSource> volumeOf(const ImportSource& s, uint64_t t) {
    const std::string& who = s.headerPath.empty() ? s.dataPath : s.headerPath;
    if (t >= s.timesteps) return fail(who, ": volume ", t, " of ", s.timesteps);
    if (s.timesteps == 1) return s;
    if (s.decoder || s.encoding != Encoding::kBinary)
        return fail(who, ": a 4-D file with ", s.encoding == Encoding::kAscii ? "ASCII" : "decoded",
                    " data is not supported (only binary data, raw or gzip)");
    ImportSource v = s;
    v.timesteps = 1;
    const uint64_t skip = t * s.dataBytes();
    if (s.compression == Compression::kNone) v.fileOffset += skip;
    else v.streamSkip += skip;
    v.trailingAllowed = s.trailingAllowed || t + 1 < s.timesteps;
    v.notes.push_back("volume " + std::to_string(t) + " of " + std::to_string(s.timesteps) +
                      " of a 4-D file");
    return v;
}

Status validateSource(const ImportSource& s) {
    const std::string& who = s.headerPath.empty() ? s.dataPath : s.headerPath;
    static const char* kAxis[3] = {"x", "y", "z"};
    for (int a = 0; a < 3; ++a)
        if (s.dims[a] == 0) return fail(who, ": dimension ", kAxis[a], " is 0");
    auto bytes = checkedVolumeBytes(s.dims, sampleSize(s.sampleType));
    if (!bytes) return fail(who, ": ", bytes.message());
    // BrickLayout's own limits, checked here so the message names the file. Arithmetic only:
    // building a layout would make per-axis tables as long as the dims, millions of entries
    // for a header of a few bytes, before the file is known to hold such a volume.
    if (Status lim = BrickLayout::checkLimits(s.dims, BrickShape{1, 1, 1}); !lim)
        return fail(who, ": ", lim.message());
    for (int a = 0; a < 3; ++a)
        if (!std::isfinite(s.spacing[a]) || s.spacing[a] <= 0)
            return fail(who, ": spacing along ", kAxis[a], " is ", s.spacing[a],
                        " (must be a positive number)");
    if (s.decoder) return {};  // the importer has checked its files; the decoder checks the data

    struct stat st {};
    if (::stat(s.dataPath.c_str(), &st) != 0)
        return fail(s.dataPath, ": cannot open the data file: ", std::strerror(errno));
    if (!S_ISREG(st.st_mode)) return fail(s.dataPath, ": data file is not a regular file");
    const uint64_t size = uint64_t(st.st_size);
    if (s.fileOffset > size)
        return fail(s.dataPath, ": truncated: the data should start at byte ", s.fileOffset,
                    " but the file has only ", size, " bytes");
    if (s.timesteps > 1 && *bytes > UINT64_MAX / s.timesteps)
        return fail(who, ": ", s.timesteps, " volumes of ", *bytes, " bytes overflow 64 bits");
    if (s.compression == Compression::kNone && s.encoding == Encoding::kBinary) {
        const uint64_t need = *bytes * s.timesteps;
        const uint64_t have = size - s.fileOffset;
        const std::string what =
            fail(s.dims[0], " x ", s.dims[1], " x ", s.dims[2], " ", sampleTypeName(s.sampleType),
                 s.timesteps > 1 ? " x " + std::to_string(s.timesteps) + " volumes" : "")
                .message;
        const bool wrongSize = have < need || (have > need && !s.trailingAllowed);
        const std::string hint =
            wrongSize && gzipAt(s.dataPath, s.fileOffset)
                ? " (the data starts like gzip, but " +
                      std::string(s.format == "raw" ? "the name does not end in .gz"
                                                    : "the header says it is not compressed") +
                      ")"
                : std::string();
        if (have < need)
            return fail(s.dataPath, ": truncated: ", what, " needs ", need, " bytes from offset ",
                        s.fileOffset, " but the file has only ", have, " bytes there (",
                        size, " in all)", hint);
        if (have > need && !s.trailingAllowed)
            return fail(s.dataPath, ": size mismatch: ", what, " needs ", need,
                        " bytes from offset ", s.fileOffset, " but the file has ", have,
                        " bytes there (", size, " in all); wrong dims, type or offset?", hint);
    }
    return {};
}

}  // namespace vmdsm::volume
