// The body every importer harness shares (tests/fuzz/import_*.cpp): the input becomes a file on
// tmpfs (fuzz_util.h), the importer reads its header, and if the header is accepted the first
// voxels are streamed through VoxelStream (or the format's decoder) as the bricker would, so the
// gzip, zlib, ASCII and library decoders behind a valid header are fuzzed too. Reading stops
// after kMaxVoxelBytes, so a header that claims a huge volume costs nothing; a decoder that
// says it holds more than kMaxDecoderBytes at once is not opened (the bricker's memory plan
// would refuse it). Every refusal is an error value; nothing may crash, hang or leak.
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "fuzz_util.h"
#include "volume/importers/importers.h"
#include "volume/importers/voxel_stream.h"

namespace vmdsm::fuzz {

inline constexpr uint64_t kMaxVoxelBytes = 256 * 1024;
inline constexpr uint64_t kMaxDecoderBytes = uint64_t(64) << 20;

// Streams up to kMaxVoxelBytes of an accepted source; the whole of a small one, then finish().
inline void readVoxels(const volume::ImportSource& s) {
    if (s.decoderBytes > kMaxDecoderBytes) return;
    auto stream = volume::VoxelStream::open(s);
    if (!stream) return;
    const uint64_t total = s.dataBytes();
    const uint64_t want = std::min(total, kMaxVoxelBytes);
    std::vector<uint8_t> buf(4096);
    uint64_t done = 0;
    while (done < want) {
        // Whole samples: ASCII sources need reads of a multiple of the sample size.
        uint64_t n = std::min<uint64_t>(buf.size(), want - done);
        n -= n % volume::sampleSize(s.sampleType);
        if (n == 0) break;
        if (!(*stream)->read(buf.data(), n)) return;
        done += n;
    }
    if (done == total) (void)(*stream)->finish();
}

// Writes the input to `name` in the scratch directory, imports it with `import` (a callable
// taking the path) and streams the voxels of an accepted source.
template <typename Import>
void importBytes(const char* name, const uint8_t* data, size_t size, Import import) {
    const std::string path = writeScratch(name, data, size);
    auto s = import(path);
    if (!s) return;
    if (s->dims[0] == 0 || s->dims[1] == 0 || s->dims[2] == 0) std::abort();  // validateSource
    (void)s->describe();
    (void)s->toJson();
    readVoxels(*s);
}

}  // namespace vmdsm::fuzz
