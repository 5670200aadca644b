#include "volume/volume_header.h"

#include <zlib.h>

#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <type_traits>
#include <vector>

#include "base/json_reader.h"
#include "volume/macrocell_grid.h"

namespace vmdsm::volume {

using nlohmann::json;

namespace {

// The header's own checksum: CRC-32 (zlib) of the compact JSON text of every other field.
// nlohmann::json keeps object keys sorted, so the text is the same after a parse and a dump.
std::string headerChecksum(const json& withoutChecksum) {
    const std::string text = withoutChecksum.dump();
    const uLong crc = ::crc32(::crc32(0L, Z_NULL, 0), reinterpret_cast<const Bytef*>(text.data()),
                              uInt(text.size()));
    char hex[9];
    std::snprintf(hex, sizeof hex, "%08" PRIx32, uint32_t(crc));
    return hex;
}

}  // namespace

json VolumeHeader::toJson() const {
    json j = toJsonWithoutChecksum();
    j[kChecksumKey] = headerChecksum(j);
    return j;
}

json VolumeHeader::toJsonWithoutChecksum() const {
    json levels = json::array();
    for (const auto& l : macrocellLevels) levels.push_back({l[0], l[1], l[2]});
    const uint64_t edge = shape.edge();
    json j{
        {"format", "vmdsm-bricked"},
        {"version", kFormatVersion},
        {"dims", {dims[0], dims[1], dims[2]}},
        {"voxel_type", std::string(voxelTypeName(voxelType))},
        {"spacing", {spacing[0], spacing[1], spacing[2]}},
        {"value_range", {valueMin, valueMax}},
        {"bricking",
         {{"level1", shape.n},
          {"level2", shape.m},
          {"level3", shape.o},
          {"brick_edge", edge},
          {"brick_bytes", edge * edge * edge * voxelSize(voxelType)},
          {"padding", "clamp-to-edge"}}},
        {"macrocells",
         {{"cells_per_macrocell", macrocell.cellsPerMacrocell},
          {"group", macrocell.group},
          {"levels", levels},
          {"offset", macrocellOffset},
          {"bytes", macrocellBytes}}},
        {"data_offset", dataOffset},
        {"data_bytes", dataBytes},
        {"file_bytes", fileBytes},
        {"provenance", provenance},
    };
    if (indexToWorld) j["index_to_world"] = indexToWorld->toJson();
    if (valueScale) j["value_scale"] = valueScale->toJson();
    return j;
}

namespace {

template <typename T>
struct IsVector : std::false_type {};
template <typename U>
struct IsVector<std::vector<U>> : std::true_type {};

// Through base::readJson, which checks each number against the type's range: nlohmann's own
// get<uint64_t>() of 6.5e30 is an out-of-range float conversion, undefined behaviour (UBSan,
// the volume_header fuzz harness, corpus/volume_header/crash-float-dims).
template <typename T>
Status getField(const json& j, const char* key, T& out, const std::string& path) {
    auto it = j.find(key);
    if (it == j.end()) return fail(path, ": header field '", key, "' is missing");
    auto wrong = [&](const Error& e) {
        return fail(path, ": header field '", key, "' has the wrong type (", e.message, ")");
    };
    if constexpr (IsVector<T>::value) {
        if (!it->is_array()) return wrong(base::jsonTypeError(key, "an array", *it));
        T v;
        for (size_t i = 0; i < it->size(); ++i) {
            auto e = base::readJson<typename T::value_type>((*it)[i], base::jsonPath(key, i));
            if (!e) return wrong(e.error());
            v.push_back(*e);
        }
        out = std::move(v);
    } else {
        auto e = base::readJson<T>(*it, key);
        if (!e) return wrong(e.error());
        out = *e;
    }
    return {};
}

}  // namespace

Result<VolumeHeader> VolumeHeader::fromJson(const json& j, const std::string& path) {
    if (!j.is_object()) return fail(path, ": header is not a JSON object");
    VolumeHeader h;
    std::string format;
    VMDSM_TRY(getField(j, "format", format, path));
    if (format != "vmdsm-bricked") return fail(path, ": header field 'format' is '", format, "'");
    int version = 0;
    VMDSM_TRY(getField(j, "version", version, path));
    if (version != kFormatVersion)
        return fail(path, ": format version ", version, " is not supported (expected ",
                    kFormatVersion, ")");
    std::array<uint64_t, 3> dims{};
    VMDSM_TRY(getField(j, "dims", dims, path));
    h.dims = dims;
    std::string vt;
    VMDSM_TRY(getField(j, "voxel_type", vt, path));
    auto t = parseVoxelType(vt);
    if (!t) return fail(path, ": header field 'voxel_type' = '", vt, "' is unknown");
    h.voxelType = *t;
    VMDSM_TRY(getField(j, "spacing", h.spacing, path));
    std::array<double, 2> range{};
    VMDSM_TRY(getField(j, "value_range", range, path));
    h.valueMin = range[0];
    h.valueMax = range[1];
    if (!j.contains("bricking") || !j["bricking"].is_object())
        return fail(path, ": header field 'bricking' is missing");
    const json& b = j["bricking"];
    VMDSM_TRY(getField(b, "level1", h.shape.n, path));
    VMDSM_TRY(getField(b, "level2", h.shape.m, path));
    VMDSM_TRY(getField(b, "level3", h.shape.o, path));
    if (!j.contains("macrocells") || !j["macrocells"].is_object())
        return fail(path, ": header field 'macrocells' is missing");
    const json& mc = j["macrocells"];
    VMDSM_TRY(getField(mc, "cells_per_macrocell", h.macrocell.cellsPerMacrocell, path));
    VMDSM_TRY(getField(mc, "group", h.macrocell.group, path));
    std::vector<std::array<uint64_t, 3>> levels;
    VMDSM_TRY(getField(mc, "levels", levels, path));
    for (auto& l : levels) h.macrocellLevels.push_back(l);
    VMDSM_TRY(getField(mc, "offset", h.macrocellOffset, path));
    VMDSM_TRY(getField(mc, "bytes", h.macrocellBytes, path));
    VMDSM_TRY(getField(j, "data_offset", h.dataOffset, path));
    VMDSM_TRY(getField(j, "data_bytes", h.dataBytes, path));
    VMDSM_TRY(getField(j, "file_bytes", h.fileBytes, path));
    if (j.contains("provenance")) h.provenance = j["provenance"];
    if (auto it = j.find("index_to_world"); it != j.end()) {
        auto xf = WorldTransform::fromJson(*it, path + ": header field 'index_to_world'");
        if (!xf) return xf.error();
        const std::array<double, 3> s = xf->spacing();
        for (int a = 0; a < 3; ++a)
            if (!(std::fabs(s[a] - h.spacing[a]) <= 1e-6 * h.spacing[a]))
                return fail(path, ": header field 'index_to_world': column ", a, " has length ",
                            s[a], " but 'spacing'[", a, "] is ", h.spacing[a]);
        h.indexToWorld = *xf;
    }
    if (auto it = j.find("value_scale"); it != j.end()) {
        auto v = ValueScale::fromJson(*it, path + ": header field 'value_scale'");
        if (!v) return v.error();
        h.valueScale = *v;
    }

    // Arithmetic only: a layout's tables are as long as the dims, which the file is not yet
    // known to hold (a 4 KB header claiming 16e6 voxels a side would cost seconds).
    if (Status lim = BrickLayout::checkLimits(h.dims, h.shape); !lim)
        return fail(path, ": header field 'dims' or 'bricking': ", lim.message());
    const uint64_t totalBytes = BrickLayout::totalBytesFor(h.dims, h.voxelType, h.shape);
    if (h.macrocell.cellsPerMacrocell < 1 || h.macrocell.cellsPerMacrocell > 1024 ||
        h.macrocell.group < 2 || h.macrocell.group > 64)
        return fail(path, ": header field 'macrocells' has bad parameters");
    if (h.dataOffset % kPageAlign || h.dataOffset < 16)
        return fail(path, ": header field 'data_offset' = ", h.dataOffset,
                    " is not page-aligned");
    if (h.dataBytes != totalBytes)
        return fail(path, ": header field 'data_bytes' = ", h.dataBytes, " but dims and bricking ",
                    "need ", totalBytes);
    if (h.macrocellOffset < h.dataOffset + h.dataBytes || h.macrocellOffset % kPageAlign)
        return fail(path, ": header field 'macrocells.offset' is inconsistent");
    if (h.fileBytes != h.macrocellOffset + h.macrocellBytes)
        return fail(path, ": header field 'file_bytes' is inconsistent");
    // The layout the writer produces, exactly: the macrocells start at the first page after the
    // bricks, and their levels and size are the ones dims and the macrocell parameters give.
    if (h.macrocellOffset != alignUp(h.dataOffset + h.dataBytes, kPageAlign))
        return fail(path, ": header field 'macrocells.offset' = ", h.macrocellOffset,
                    " is not the first page after the bricks (", h.dataOffset, " + ", h.dataBytes,
                    " bytes)");
    const std::vector<Dims3> expected = MacrocellGrid::levelDims(h.dims, h.macrocell);
    if (h.macrocellLevels != expected)
        return fail(path, ": header field 'macrocells.levels' does not match dims and the ",
                    "macrocell parameters (", expected.size(), " levels expected)");
    uint64_t cells = 0;
    for (const Dims3& l : expected) cells += l[0] * l[1] * l[2];
    if (h.macrocellBytes != cells * 2 * sizeof(float))
        return fail(path, ": header field 'macrocells.bytes' = ", h.macrocellBytes, " but ",
                    cells, " macrocells need ", cells * 2 * sizeof(float));
    // Last, so that a field that is wrong on its own is named above; this finds the rest of a
    // damaged or edited header. Headers written before the checksum existed have none.
    if (auto it = j.find(kChecksumKey); it != j.end()) {
        if (!it->is_string())
            return fail(path, ": header field '", kChecksumKey, "' is not a string");
        json rest = j;
        rest.erase(kChecksumKey);
        const std::string want = headerChecksum(rest);
        if (it->get<std::string>() != want)
            return fail(path, ": header checksum mismatch (stored ", it->get<std::string>(),
                        ", computed ", want, "): the header was damaged or edited");
        h.hasChecksum = true;
    }
    return h;
}

}  // namespace vmdsm::volume
