// generateDataset: writes every brick of a ProceduralVolume into a bricked dataset file (the body
// of `vmdsm gen`), in parallel, through DatasetWriter (so a failed or interrupted run leaves
// nothing that looks valid, and a full disk is reported before any work is done).
//
// Threads: `threads` workers each take the next brick number from a shared counter, fill it into
// their own buffer and write it (DatasetWriter::writeBrick is thread-safe). The bytes written do
// not depend on the thread count (ProceduralVolume::fillBrick is deterministic). The calling
// thread reports progress and joins; `progress` is only ever called on the calling thread.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include <nlohmann/json.hpp>

#include "volume/procedural.h"
#include "volume/volume_header.h"

namespace vmdsm::volume {

struct GenerateOptions {
    unsigned threads = 1;
    MacrocellParams macrocell{};
    // Merged into the header's provenance after ProceduralVolume::provenance() (e.g. "command").
    nlohmann::json extraProvenance = nlohmann::json::object();
    // (phase, done, total) with phase "bricks" then "macrocells"; called about 10 times a second.
    std::function<void(const char* phase, uint64_t done, uint64_t total)> progress;
};

// The `vmdsm gen` command that regenerates exactly this volume ("vmdsm gen rm --dims 256 256 256
// --type uint8 --brick-levels 4 4 2 --timestep 270 --seed 1"), recorded as the provenance's
// "command" by `vmdsm gen` and by the Python module's vmdsm.gen, so both write the same bytes.
std::string genCommandLine(const GenSpec& spec);

Result<VolumeHeader> generateDataset(const ProceduralVolume& volume, const std::string& path,
                                     const GenerateOptions& options);

}  // namespace vmdsm::volume
