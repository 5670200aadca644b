// Harness: the header of a bricked dataset, .vmdsm (volume/volume_header.h, BrickedVolume::open).
//
// Input: byte 0 holds flags, the rest is the JSON header. The harness lays out a file as the
// writer does (magic, length, JSON) and, with flag 1, pads it with zeros to the "file_bytes" the
// JSON names (up to 4 MiB), so the size check passes and the checks after it (the macrocell
// block, the mapping) are reached. With flag 2 it first replaces "header_crc32" by the right
// checksum of the JSON as parsed, so mutations of the other fields get past the checksum, which
// is checked last. The file is read with readHeader() and open(); an opened volume's first
// brick and voxel are read. Every refusal is an error value; nothing may crash or leak.
#include <zlib.h>

#include <cinttypes>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "fuzz_util.h"
#include "volume/bricked_volume.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    using namespace vmdsm::volume;
    if (size < 1) return 0;
    const uint8_t flags = data[0];
    std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
    nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
    if ((flags & 2) && j.is_object() && j.contains(VolumeHeader::kChecksumKey)) {
        j.erase(VolumeHeader::kChecksumKey);
        const std::string compact = j.dump();
        const auto* bytes = reinterpret_cast<const Bytef*>(compact.data());
        const uLong crc = ::crc32(::crc32(0L, Z_NULL, 0), bytes, uInt(compact.size()));
        char hex[9];
        std::snprintf(hex, sizeof hex, "%08" PRIx32, uint32_t(crc));
        j[VolumeHeader::kChecksumKey] = hex;
        text = j.dump();
    }
    std::string file(kMagic, sizeof kMagic);
    const uint64_t len = text.size();
    file.append(reinterpret_cast<const char*>(&len), 8);
    file += text;
    if ((flags & 1) && j.is_object()) {
        auto it = j.find("file_bytes");
        if (it != j.end() && it->is_number_unsigned()) {
            const uint64_t want = it->get<uint64_t>();
            if (want > file.size() && want <= (uint64_t(4) << 20)) file.resize(want, '\0');
        }
    }
    const std::string path = vmdsm::fuzz::writeScratch("in.vmdsm", file);
    auto h = BrickedVolume::readHeader(path);
    auto v = BrickedVolume::open(path);
    if (v && !h) std::abort();  // open() checks at least what readHeader() checks
    if (v) {
        std::vector<uint8_t> brick(v->layout().bytesPerBrick());
        if (!v->readBrick(0, brick.data())) std::abort();
        (void)v->voxel(0, 0, 0);
    }
    return 0;
}
