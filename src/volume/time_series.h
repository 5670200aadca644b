// TimeSeries: a time-varying dataset as `vmdsm brick` writes it from several inputs (a list, a
// glob, a printf pattern with --timesteps, a 4-D NIfTI or NRRD): one ordinary bricked dataset
// file per timestep (volume_header.h, readable by every existing reader) plus a small manifest
// that lists them (docs/formats.md, "Time series").
//
// Manifest layout: the 8-byte magic "VMDSMTS1", a newline, then JSON:
//   {"format": "vmdsm-series", "version": 1, "dims": [x, y, z], "voxel_type": "uint8",
//    "spacing": [..], "brick_levels": [n, m, o], "macrocells": [cells, group],
//    "value_range": [min, max] (over every step),
//    "steps": [{"timestep": 0, "file": "sim.t0000.vmdsm", "value_range": [..],
//               "header_crc32": "...", "file_bytes": N, "source": "sim_0000.nrrd"}, ...],
//    "provenance": {...}}
// Step files are named relative to the manifest's directory. Timesteps are distinct,
// non-negative and increasing. open() checks the manifest and every step file's header (dims,
// type, bricking, macrocell parameters equal to the manifest's; header CRC and size equal to the
// ones recorded when it was written), so a step file replaced or damaged after the manifest was
// written is refused, naming it.
//
// writeManifest() writes "<path>.tmp-<pid>", fsyncs it and renames it over `path`: a failed run
// never leaves a manifest that reads as valid.
//
// Plain value type; const methods from any thread.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "volume/volume_header.h"

namespace vmdsm::volume {

inline constexpr char kSeriesMagic[8] = {'V', 'M', 'D', 'S', 'M', 'T', 'S', '1'};

struct SeriesStep {
    int timestep = 0;
    std::string file;    // as in the manifest: relative to its directory (or absolute)
    double valueMin = 0, valueMax = 0;
    std::string headerCrc;  // the step file's header_crc32
    uint64_t fileBytes = 0;
    std::string source;  // the input it was bricked from
};

class TimeSeries {
public:
    // Reads and checks the manifest and every step's header (see above).
    static Result<TimeSeries> open(const std::string& path);
    // True when `path` starts with the series magic (cheap; false on any error).
    static bool isSeries(const std::string& path);

    // The manifest's JSON for `steps`, whose files share `first`'s dims, type and bricking.
    static nlohmann::json manifestJson(const std::vector<SeriesStep>& steps,
                                       const VolumeHeader& first,
                                       const nlohmann::json& provenance);
    static Status writeManifest(const std::string& path, const nlohmann::json& manifest);

    const std::string& path() const { return path_; }
    const VolumeHeader& firstHeader() const { return first_; }  // step 0's header
    const std::vector<SeriesStep>& steps() const { return steps_; }
    size_t size() const { return steps_.size(); }
    // The file of step i, resolved against the manifest's directory.
    std::string stepPath(size_t i) const;
    std::optional<size_t> indexOf(int timestep) const;
    // The step shown for `timestep`: the last one at or before it, else the first (a series
    // sampled every 10 steps shows step 10 for 10..19, as a slider over 0..last expects).
    size_t stepAtOrBefore(int timestep) const;
    double valueMin() const { return valueMin_; }
    double valueMax() const { return valueMax_; }
    const nlohmann::json& manifest() const { return json_; }
    // "0..270 step 10 (28 timesteps)", "0, 3, 7 (3 timesteps)".
    std::string describeTimesteps() const;

private:
    std::string path_;
    VolumeHeader first_;
    std::vector<SeriesStep> steps_;
    double valueMin_ = 0, valueMax_ = 0;
    nlohmann::json json_;
};

}  // namespace vmdsm::volume
