// VolumeHeader: the JSON header of a bricked dataset file, and the file's fixed layout.
//
// File layout (all integers little-endian):
//   [0, 8)            magic "VMDSMBV1"
//   [8, 16)           uint64 length L of the JSON header
//   [16, 16 + L)      JSON header (see toJson), then zeros
//   [dataOffset, …)   level-3 bricks in brick-number order (BrickLayout), bytesPerBrick each
//   [macrocellOffset, …) macrocell hierarchy: for each level from finest to coarsest,
//                     nx·ny·nz (min, max) float32 pairs, x slowest (MacrocellGrid)
// dataOffset and macrocellOffset are multiples of 4096 so the data can be mmapped. The header is
// written last, after the data has been flushed, and the file is renamed into place only then:
// a file without the magic, or whose size differs from "file_bytes", is never accepted. Every
// offset and length is checked against that layout (data after the header's pages, macrocells on
// the first page after the bricks, their levels and size from dims), and the header carries a
// CRC-32 of itself ("header_crc32"), checked last, so an edited or damaged header is refused.
//
// Plain value type.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "volume/brick_layout.h"
#include "volume/result.h"
#include "volume/world_transform.h"

namespace vmdsm::volume {

inline constexpr char kMagic[8] = {'V', 'M', 'D', 'S', 'M', 'B', 'V', '1'};
inline constexpr uint64_t kPageAlign = 4096;
inline constexpr uint64_t kHeaderReserve = 65536;  // JSON header must fit before the data
inline constexpr int kFormatVersion = 1;

struct MacrocellParams {
    uint32_t cellsPerMacrocell = 8;  // bottom level: about 8³ cells (paper §3)
    uint32_t group = 4;              // each level above groups 4³ macrocells of the one below
    bool operator==(const MacrocellParams&) const = default;
};

struct VolumeHeader {
    Dims3 dims{};
    VoxelType voxelType = VoxelType::kUint8;
    std::array<double, 3> spacing{1.0, 1.0, 1.0};
    double valueMin = 0, valueMax = 0;  // over the real (unpadded) voxels
    BrickShape shape{};
    MacrocellParams macrocell{};
    std::vector<Dims3> macrocellLevels;  // dims of each level, finest first
    uint64_t dataOffset = kHeaderReserve;
    uint64_t dataBytes = 0;
    uint64_t macrocellOffset = 0;
    uint64_t macrocellBytes = 0;
    uint64_t fileBytes = 0;
    nlohmann::json provenance = nlohmann::json::object();  // source, command, created, ...
    // "index_to_world": where the voxels are in the world (world_transform.h), from the input's
    // orientation fields. Absent (files written before it, inputs without orientation): the
    // spacing-only transform diag(spacing). When present its column lengths are `spacing`.
    std::optional<WorldTransform> indexToWorld;
    // "value_scale": the linear map applied to the input's values before they were stored.
    std::optional<ValueScale> valueScale;
    bool hasChecksum = false;  // read: the header carried "header_crc32" (and it matched)

    static constexpr const char* kChecksumKey = "header_crc32";

    // Every field, and "header_crc32": the CRC-32 of the compact JSON of all the others.
    nlohmann::json toJson() const;
    nlohmann::json toJsonWithoutChecksum() const;
    // Validates every field; errors name `path` and the field.
    static Result<VolumeHeader> fromJson(const nlohmann::json& j, const std::string& path);
    // indexToWorld, or the spacing-only transform when there is none.
    WorldTransform worldTransform() const {
        return indexToWorld ? *indexToWorld : WorldTransform::fromSpacing(spacing);
    }
    Result<BrickLayout> layout() const { return BrickLayout::create(dims, voxelType, shape); }
};

inline uint64_t alignUp(uint64_t v, uint64_t a) { return (v + a - 1) / a * a; }

}  // namespace vmdsm::volume
