// ByteSource: a sequential source of bytes, the layer under VoxelStream (voxel_stream.h). The
// stream's own sources (file, zlib inflater, ASCII parser) are in voxel_stream.cpp; formats whose
// voxels are decoded by a library (TIFF pages, HDF5 hyperslabs, DICOM slices, VTK XML blocks)
// provide their own through ImportSource::decoder.
//
// One thread at a time. A source owns whatever it reads from (descriptors, library handles).
#pragma once

#include <cstdint>

#include "volume/result.h"

namespace vmdsm::volume {

class ByteSource {
public:
    virtual ~ByteSource() = default;
    // Up to n bytes into dst; 0 only at the end of the data.
    virtual Result<uint64_t> readSome(void* dst, uint64_t n) = 0;
    // Bytes taken from the underlying file(s) so far (compressed bytes for an inflater).
    virtual uint64_t inputBytes() const = 0;
    // Bytes of the file after the end of a compressed stream, once it has ended (0 otherwise).
    virtual uint64_t trailingBytes() const { return 0; }
};

}  // namespace vmdsm::volume
