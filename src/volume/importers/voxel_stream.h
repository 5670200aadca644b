// VoxelStream: the voxels of an ImportSource, read once, front to back, in file order.
//
// Below it sit three byte sources (byte_source.h): a file read with large preads (uncompressed data), a zlib
// inflater that streams gzip or zlib data in 1 MiB input chunks (concatenated gzip members
// included), and an ASCII number parser that turns text into binary samples of the source's
// type (native byte order). Nothing is ever read whole into memory. A source with a decoder
// (ImportSource::decoder: TIFF, VTK XML, HDF5, DICOM) reads through the decoder's ByteSource
// instead.
//
// read() delivers exactly the bytes asked for or fails with the file's name and how far the data
// got ("truncated: the data ends after N of M voxel bytes"). finish() is called after the last
// voxel: it reads what follows (so a gzip stream's CRC is checked) and fails if there is more
// data than dims × type and the format does not allow trailing bytes.
//
// One thread at a time. Owns its file descriptor.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "volume/importers/byte_source.h"
#include "volume/importers/import_source.h"
#include "volume/result.h"

namespace vmdsm::volume {

class VoxelStream {
public:
    // Opens s.dataPath and positions at the first voxel (skipping fileOffset and streamSkip).
    static Result<std::unique_ptr<VoxelStream>> open(const ImportSource& s);

    // Exactly n bytes (binary samples in the source's byte order; ASCII is parsed to native
    // order, and byteOrder() says which). For ASCII, n must be a multiple of the sample size.
    Status read(void* dst, uint64_t n);
    Status finish();
    uint64_t bytesRead() const { return done_; }
    uint64_t inputBytes() const { return src_->inputBytes(); }
    // The byte order of what read() delivers.
    ByteOrder byteOrder() const { return order_; }

private:
    VoxelStream() = default;
    ImportSource s_;
    std::unique_ptr<ByteSource> src_;
    uint64_t done_ = 0;
    ByteOrder order_ = ByteOrder::kLittle;
};

// Building blocks for decoders (ImportSource::decoder), the same sources VoxelStream uses:
// bytes [begin, end) of a file read with large preads, and whitespace-separated ASCII numbers
// from `in` delivered as binary samples of `type` in native byte order (errors name `path`).
Result<std::unique_ptr<ByteSource>> openFileRange(const std::string& path, uint64_t begin,
                                                  uint64_t end);
std::unique_ptr<ByteSource> asciiSamples(const std::string& path, std::unique_ptr<ByteSource> in,
                                         SampleType type);

// The first maxBytes of a file after decompression if it is gzip/zlib (detected from its first
// bytes), else as stored; *compressed tells which. For binary headers (NIfTI, MRC).
Result<std::string> readDecodedPrefix(const std::string& path, uint64_t maxBytes,
                                      bool* compressed);
// True if the file starts with the gzip magic (1f 8b).
bool looksGzip(const std::string& path);

}  // namespace vmdsm::volume
