// `vmdsm info DATASET`: header, value range, brick and macrocell statistics.
#include <cstdio>
#include <string>

#include "app/commands.h"
#include "app/dataset_input.h"
#include "base/format.h"
#include "volume/bricked_volume.h"
#include "volume/time_series.h"

namespace vmdsm::app {

namespace {

using base::formatBytes;

// The index-to-world transform and the value scale of `h`.
void printWorld(const volume::VolumeHeader& h) {
    const volume::WorldTransform t = h.worldTransform();
    std::printf("to world     %s, %s (world = M * (i, j, k, 1))\n",
                h.indexToWorld ? t.space.c_str() : "spacing only",
                h.indexToWorld ? (t.determinant() < 0 ? "left-handed (flipped)" : "right-handed")
                               : "no orientation in the input");
    for (int r = 0; r < 4; ++r)
        std::printf("  M row %d    %s\n", r, volume::formatTransformRow(t, r).c_str());
    if (h.valueScale)
        std::printf("values       stored = %g * file value + %g (%s%s applied)\n",
                    h.valueScale->slope, h.valueScale->intercept, h.valueScale->from.c_str(),
                    h.valueScale->perSlice ? ", per slice: the first slice's shown" : "");
}

// A time series (volume/time_series.h): its timesteps and each one's value range and file.
int runSeriesInfo(const std::string& path, bool json) {
    auto ts = volume::TimeSeries::open(path);
    if (!ts) {
        std::fprintf(stderr, "vmdsm info: error: %s\n", ts.message().c_str());
        return 1;
    }
    if (json) {
        std::printf("%s\n", ts->manifest().dump(2).c_str());
        return 0;
    }
    const auto& h = ts->firstHeader();
    std::printf("series       %s  (one bricked dataset per timestep)\n", path.c_str());
    std::printf("timesteps    %s\n", ts->describeTimesteps().c_str());
    std::printf("dims         %llu x %llu x %llu  (%s)\n", (unsigned long long)h.dims[0],
                (unsigned long long)h.dims[1], (unsigned long long)h.dims[2],
                std::string(volume::voxelTypeName(h.voxelType)).c_str());
    std::printf("spacing      %g %g %g\n", h.spacing[0], h.spacing[1], h.spacing[2]);
    std::printf("value range  [%g, %g] over every timestep\n", ts->valueMin(), ts->valueMax());
    printWorld(h);  // every step's (vmdsm brick refuses a series whose orientations differ)
    std::printf("bricking     levels %u/%u/%u, macrocells %u^3 cells, group %u^3, stored per "
                "timestep in its file\n",
                h.shape.n, h.shape.m, h.shape.o, h.macrocell.cellsPerMacrocell, h.macrocell.group);
    uint64_t bytes = 0;
    for (const auto& s : ts->steps()) bytes += s.fileBytes;
    std::printf("files        %zu, %s in all\n", ts->size(), formatBytes(double(bytes), 2).c_str());
    std::printf("  timestep  value range           file\n");
    for (const auto& s : ts->steps()) {
        char range[64];
        std::snprintf(range, sizeof range, "[%g, %g]", s.valueMin, s.valueMax);
        std::printf("  %8d  %-20s  %s\n", s.timestep, range, s.file.c_str());
    }
    return 0;
}

int runInfo(const std::string& path, bool json, double iso, bool haveIso) {
    if (volume::TimeSeries::isSeries(path)) return runSeriesInfo(path, json);
    if (Status st = checkBrickedDataset(path); !st.ok()) {  // a scan to brick gets the hint
        std::fprintf(stderr, "vmdsm info: error: %s\n", st.message().c_str());
        return 1;
    }
    auto vol = volume::BrickedVolume::open(path);
    if (!vol) {
        std::fprintf(stderr, "vmdsm info: error: %s\n", vol.message().c_str());
        return 1;
    }
    const auto& h = vol->header();
    const auto& l = vol->layout();
    const auto& g = vol->macrocells();
    if (json) {
        std::printf("%s\n", h.toJson().dump(2).c_str());
        return 0;
    }
    std::printf("dataset      %s\n", path.c_str());
    std::printf("dims         %llu x %llu x %llu  (%s voxels, %s)\n",
                (unsigned long long)h.dims[0], (unsigned long long)h.dims[1],
                (unsigned long long)h.dims[2],
                std::to_string(h.dims[0] * h.dims[1] * h.dims[2]).c_str(),
                std::string(volume::voxelTypeName(h.voxelType)).c_str());
    std::printf("spacing      %g %g %g\n", h.spacing[0], h.spacing[1], h.spacing[2]);
    std::printf("value range  [%g, %g]\n", h.valueMin, h.valueMax);
    printWorld(h);
    std::printf("bricks       %llu x %llu x %llu = %llu level-3 bricks of %llu^3 voxels (%s), "
                "levels %u/%u/%u\n",
                (unsigned long long)l.bricksPerAxis()[0], (unsigned long long)l.bricksPerAxis()[1],
                (unsigned long long)l.bricksPerAxis()[2], (unsigned long long)l.numBricks(),
                (unsigned long long)l.brickEdge(),
                formatBytes(double(l.bytesPerBrick()), 2).c_str(), h.shape.n, h.shape.m, h.shape.o);
    std::printf("padded dims  %llu x %llu x %llu  (data %s, file %s)\n",
                (unsigned long long)l.paddedDims()[0], (unsigned long long)l.paddedDims()[1],
                (unsigned long long)l.paddedDims()[2], formatBytes(double(h.dataBytes), 2).c_str(),
                formatBytes(double(h.fileBytes), 2).c_str());
    std::printf("macrocells   %d levels, bottom %u^3 cells, group %u^3\n", g.numLevels(),
                h.macrocell.cellsPerMacrocell, h.macrocell.group);
    for (int lv = 0; lv < g.numLevels(); ++lv) {
        const auto& d = g.dims(lv);
        const auto& mm = g.level(lv);
        uint64_t active = 0, constant = 0;
        for (const auto& m : mm) {
            if (haveIso && m.contains(float(iso))) ++active;
            if (m.min == m.max) ++constant;
        }
        std::printf("  level %d    %llu x %llu x %llu (%llu cells each)  constant %.1f%%", lv,
                    (unsigned long long)d[0], (unsigned long long)d[1], (unsigned long long)d[2],
                    (unsigned long long)g.cellsPer(lv), 100.0 * double(constant) / double(mm.size()));
        if (haveIso) std::printf("  span isovalue %g: %.1f%%", iso, 100.0 * double(active) / double(mm.size()));
        std::printf("\n");
    }
    if (!h.provenance.empty()) std::printf("provenance   %s\n", h.provenance.dump().c_str());
    return 0;
}

}  // namespace

void addInfoCommand(CLI::App& app, int& exitCode) {
    auto* cmd = app.add_subcommand("info", "Print a bricked dataset's header, value range, brick "
                                           "and macrocell statistics");
    auto path = std::make_shared<std::string>();
    auto json = std::make_shared<bool>(false);
    auto iso = std::make_shared<double>(0);
    cmd->add_option("DATASET,--dataset", *path, "Bricked dataset file (.vmdsm)")->required();
    cmd->add_flag("--json", *json, "Print the raw JSON header on stdout");
    auto* isoOpt = cmd->add_option("--isovalue", *iso,
                                   "Also report the share of macrocells that span this isovalue");
    cmd->footer(
        "Prints the dims, voxel type, spacing and value range, the index-to-world transform and any value scaling, the level-3 bricks (count, size, "
        "padding), each macrocell level with its share of constant macrocells (and, with "
        "--isovalue, of those an isosurface passes through), and the provenance. For a time series "
        "(the manifest vmdsm brick writes from several inputs) it lists the timesteps with each "
        "one's value range and file (vmdsm info on a step's file shows that step). The file format "
        "is described in docs/formats.md. A file that is truncated, unfinished (a left-over "
        "*.tmp-* from an interrupted run) or foreign is refused with the reason; exit status 1.\n"
        "Examples:\n"
        "  vmdsm info rm.vmdsm --isovalue 127.5\n"
        "  vmdsm info --json rm.vmdsm      (the JSON header)");
    cmd->callback([=, &exitCode] { exitCode = runInfo(*path, *json, *iso, isoOpt->count() > 0); });
}

}  // namespace vmdsm::app
