#include "volume/generate.h"

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "base/parallel_for.h"
#include "volume/dataset_writer.h"

namespace vmdsm::volume {

std::string genCommandLine(const GenSpec& s) {
    std::string c = "vmdsm gen " + s.kind + " --dims " + std::to_string(s.dims[0]) + " " +
                    std::to_string(s.dims[1]) + " " + std::to_string(s.dims[2]) + " --type " +
                    std::string(voxelTypeName(s.type)) + " --brick-levels " +
                    std::to_string(s.shape.n) + " " + std::to_string(s.shape.m) + " " +
                    std::to_string(s.shape.o);
    if (s.kind == "rm")
        c += " --timestep " + std::to_string(s.timestep) + " --seed " + std::to_string(s.seed);
    auto num = [](double v) {
        char b[64];
        std::snprintf(b, sizeof b, "%.17g", v);
        return std::string(b);
    };
    if (s.radius) c += " --radius " + num(*s.radius);
    if (s.minorRadius) c += " --minor-radius " + num(*s.minorRadius);
    if (s.scale) c += " --scale " + num(*s.scale);
    if (s.offset) c += " --offset " + num(*s.offset);
    return c;
}

Result<VolumeHeader> generateDataset(const ProceduralVolume& volume, const std::string& path,
                                     const GenerateOptions& options) {
    const BrickLayout& layout = volume.layout();
    DatasetInfo info;
    info.macrocell = options.macrocell;
    info.provenance = volume.provenance();
    if (options.extraProvenance.is_object())
        for (const auto& [k, v] : options.extraProvenance.items()) info.provenance[k] = v;
    auto writer = DatasetWriter::create(path, layout, info);
    if (!writer) return writer.error();

    const unsigned threads = std::max(1u, options.threads);
    const uint64_t total = layout.numBricks();
    // One brick buffer per worker, allocated on first use; each brick goes to its own offset.
    std::vector<std::vector<uint8_t>> buffers(base::parallelWorkers(total, threads));
    base::ParallelForOptions o;
    o.threads = threads;
    o.name = "gen";
    if (options.progress)
        o.progress = [&](uint64_t d, uint64_t n) { options.progress("bricks", d, n); };
    VMDSM_TRY(base::parallelFor(total, o, [&](unsigned w, uint64_t b) -> Status {
        std::vector<uint8_t>& buf = buffers[w];
        if (buf.empty()) buf.resize(layout.bytesPerBrick());
        volume.fillBrick(b, buf.data());
        return (*writer)->writeBrick(b, buf.data());
    }));

    std::function<void(uint64_t, uint64_t)> mcProgress;
    if (options.progress)
        mcProgress = [&](uint64_t d, uint64_t n) { options.progress("macrocells", d, n); };
    return (*writer)->commit(threads, mcProgress);
}

}  // namespace vmdsm::volume
