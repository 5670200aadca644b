// ImportSource: what every importer produces, the common description of a volume file that the
// out-of-core bricker (bricker.h) streams from.
//
// Voxel order in every supported file format is x fastest, then y, then z: file voxel (x, y, z)
// is element x + X·(y + Y·z) of the data, and x, y, z are BrickLayout's axes with the same names.
//
// Where the voxels are:
//   dataPath      the file holding them (== headerPath for single-file formats)
//   fileOffset    bytes of dataPath before the data; for compressed data, before the compressed
//                 stream (e.g. an attached NRRD's text header)
//   streamSkip    bytes of the decoded stream skipped before the first voxel (a .nii.gz's
//                 vox_offset, a gzip NRRD's "byte skip"); always 0 for uncompressed data
//   compression   none, or a gzip/zlib stream (the header of the stream tells which)
//   encoding      binary samples in `byteOrder`, or ASCII numbers separated by blanks
//   decoder       for formats whose voxels are not one byte stream of one file (TIFF pages,
//                 HDF5 chunks, DICOM slices, VTK XML blocks): opens a ByteSource that delivers
//                 the dims × type sample bytes in file order and in `byteOrder`, decoded by the
//                 format's library; dataPath, fileOffset, streamSkip, compression and encoding
//                 are then descriptive only. decoderBytes is the most memory the decoder holds
//                 at once (its buffers and the library's), counted in the bricker's memory plan.
//
// Sample types are those found in files; SampleType → VoxelType (storedType) is the type kept
// in the bricked volume: int8 is widened to int16 (exact), int32/uint32 become float32 when every
// value is exactly representable (checked voxel by voxel while bricking), float64 becomes float32
// (rounded; finite values beyond float32's range are refused).
//
// Plain value type (a decoder is a copyable factory; each call opens a new ByteSource).
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "volume/brick_layout.h"
#include "volume/importers/byte_source.h"
#include "volume/result.h"
#include "volume/world_transform.h"

namespace vmdsm::volume {

enum class SampleType : uint8_t { kUint8, kInt8, kUint16, kInt16, kUint32, kInt32, kFloat32, kFloat64 };

size_t sampleSize(SampleType t);
std::string_view sampleTypeName(SampleType t);
// "uint8", "int16", "float32", ... and C-like aliases ("uchar", "short", "float", "double").
std::optional<SampleType> parseSampleType(std::string_view name);
VoxelType storedType(SampleType t);
bool isFloatSample(SampleType t);

enum class ByteOrder : uint8_t { kLittle, kBig };
enum class Compression : uint8_t { kNone, kGzip };  // kGzip: gzip or zlib, auto-detected
enum class Encoding : uint8_t { kBinary, kAscii };

std::string_view byteOrderName(ByteOrder b);

using DecoderFactory = std::function<Result<std::unique_ptr<ByteSource>>()>;

struct ImportSource {
    std::string format;      // "raw", "nrrd", "metaimage", "nifti", "vtk", "mrc", "tiff", ...
    std::string headerPath;  // the file the description was read from
    std::string dataPath;    // the file holding the voxels
    Dims3 dims{};
    SampleType sampleType = SampleType::kUint8;
    ByteOrder byteOrder = ByteOrder::kLittle;
    Encoding encoding = Encoding::kBinary;
    Compression compression = Compression::kNone;
    uint64_t fileOffset = 0;
    uint64_t streamSkip = 0;
    // True where the format allows more bytes after the voxels (VTK: further attributes).
    bool trailingAllowed = false;
    std::array<double, 3> spacing{1.0, 1.0, 1.0};
    // A 4-D file (NIfTI dim[4] > 1, NRRD dimension 4): this many 3-D volumes one after another
    // in the data (the slowest axis), each dims × type; volumeOf() describes one of them.
    uint64_t timesteps = 1;
    // The input's orientation (NIfTI qform/sform, NRRD space directions/origin, MetaImage
    // TransformMatrix/Offset, DICOM ImageOrientationPatient/ImagePositionPatient), in LPS where
    // the input names an anatomical space; its column lengths are `spacing`. None: the input has
    // no orientation, and the dataset gets the spacing-only transform.
    std::optional<WorldTransform> indexToWorld;
    // Set when the delivered samples are the file's values mapped by a slope and intercept.
    std::optional<ValueScale> valueScale;
    DecoderFactory decoder;    // empty: the voxels are read from dataPath as described above
    uint64_t decoderBytes = 0;
    std::string codec;         // what the decoder reads, for describe(): "libtiff, 12 pages"
    // Facts the user should know: fields read but not applied (NIfTI scl_slope, orientation),
    // conversions (int8 → int16). Stored in the dataset's provenance.
    std::vector<std::string> notes;
    // Notes worth a warning on the terminal (a subset of notes).
    std::vector<std::string> warnings;

    uint64_t voxelCount() const { return dims[0] * dims[1] * dims[2]; }
    uint64_t dataBytes() const { return voxelCount() * sampleSize(sampleType); }
    VoxelType voxelType() const { return storedType(sampleType); }
    nlohmann::json toJson() const;
    std::string describe() const;  // one line: "nrrd 64x64x93 int16 little-endian gzip"
};

// Checks what every importer needs before it returns: each dim ≥ 1 and within BrickLayout's
// limits (the product computed without overflow), a usable spacing, and, for uncompressed binary
// data without a decoder, the data file's size against fileOffset + dims × type: shorter is "truncated", longer
// (unless trailingAllowed) is "wrong dims or type". Errors name dataPath or headerPath.
Status validateSource(const ImportSource& s);

// Volume `t` (< s.timesteps) of a 4-D file as a 3-D source of its own: the data offset (or, for
// compressed data, the stream skip) moved past the volumes before it, the ones after it allowed
// to follow. ASCII data and decoders are refused (volumes cannot be skipped to).
Result<ImportSource> volumeOf(const ImportSource& s, uint64_t t);

// dims × size without overflow, or an error naming `what` ("sizes 4294967296 x ...").
Result<uint64_t> checkedVolumeBytes(const Dims3& dims, uint64_t sampleBytes);

}  // namespace vmdsm::volume
