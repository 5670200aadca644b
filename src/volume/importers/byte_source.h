// ByteSource: a sequential source of bytes, the layer under VoxelStream (voxel_stream.h). The
// stream's own sources (file, zlib inflater, ASCII parser) are in voxel_stream.cpp; formats whose
// voxels are decoded by a library (TIFF pages, HDF5 hyperslabs, DICOM slices, VTK XML blocks)
// provide their own through ImportSource::decoder.
//
// One thread at a time. A source owns whatever it reads from (descriptors, library handles).
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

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

// A source whose data is a sequence of planes that a library decodes one at a time (TIFF pages,
// DICOM slices): plane i is decoded into plane_ when the reader reaches it and handed out from
// there, so one plane is held at a time. decodePlane(i) fills plane_ (resizing it) and adds the
// file bytes it read to input_.
class PlaneByteSource : public ByteSource {
public:
    explicit PlaneByteSource(size_t planes) : planes_(planes) {}

    Result<uint64_t> readSome(void* dst, uint64_t n) final {
        if (pos_ == plane_.size()) {
            if (next_ == planes_) return uint64_t(0);
            VMDSM_TRY(decodePlane(next_++));
            pos_ = 0;
        }
        const uint64_t k = std::min<uint64_t>(n, plane_.size() - pos_);
        std::memcpy(dst, plane_.data() + pos_, k);
        pos_ += k;
        return k;
    }
    uint64_t inputBytes() const final { return input_; }

protected:
    virtual Status decodePlane(size_t i) = 0;

    std::vector<uint8_t> plane_;  // the current plane's bytes
    uint64_t input_ = 0;          // file bytes read so far

private:
    size_t planes_, next_ = 0;
    uint64_t pos_ = 0;  // bytes of plane_ handed out
};

}  // namespace vmdsm::volume
