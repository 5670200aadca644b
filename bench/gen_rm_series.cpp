// Writes timesteps of the procedural RM-like volume (volume/procedural.h, the data `vmdsm gen rm
// --timestep T` bricks) as plain NRRD files, the input of bench/series_bench.sh and of anyone
// who wants a time series of files to try `vmdsm brick PATTERN --timesteps` on:
//
//   build/release/bench/gen_rm_series --cube 256 --timesteps 0 90 180 270
//       --out /var/tmp/rm_%03d.nrrd      (one command line)
//
// Each file is an attached raw uint8 NRRD (x fastest), voxel for voxel the generator's values
// (bricks are generated in parallel and scattered into file order). Prints the bytes written.
#include <cstdint>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>

#include "base/parallel_for.h"
#include "volume/procedural.h"

int main(int argc, char** argv) {
    CLI::App app{"Write timesteps of the RM-like procedural volume as NRRD files"};
    uint64_t cube = 128;
    std::vector<int> timesteps{0, 90, 180, 270};
    std::string out = "rm_%03d.nrrd";
    app.add_option("--cube", cube, "Volume edge in voxels")->capture_default_str();
    app.add_option("--timesteps", timesteps, "Timesteps to write (0..270)");
    app.add_option("--out", out, "Output path: a printf pattern taking the timestep")
        ->capture_default_str();
    CLI11_PARSE(app, argc, argv);
    uint64_t total = 0;
    for (int t : timesteps) {
        vmdsm::volume::GenSpec g;
        g.kind = "rm";
        g.dims = {cube, cube, cube};
        g.timestep = t;
        auto pv = vmdsm::volume::ProceduralVolume::create(g);
        if (!pv) {
            std::fprintf(stderr, "gen_rm_series: %s\n", pv.message().c_str());
            return 1;
        }
        const auto& l = (*pv)->layout();
        std::vector<uint8_t> bricked(l.totalBytes());
        vmdsm::base::ParallelForOptions o;
        o.threads = std::max(1u, std::thread::hardware_concurrency());
        o.name = "gen";
        (void)vmdsm::base::parallelFor(l.numBricks(), o, [&](unsigned, uint64_t b) {
            (*pv)->fillBrick(b, bricked.data() + b * l.bytesPerBrick());
        });
        std::string data;
        data.reserve(cube * cube * cube);
        for (uint64_t z = 0; z < cube; ++z)
            for (uint64_t y = 0; y < cube; ++y)
                for (uint64_t x = 0; x < cube; ++x) data += char(bricked[l.index(x, y, z)]);
        char path[4096];
        std::snprintf(path, sizeof path, out.c_str(), t);
        const std::string c = std::to_string(cube);
        const std::string head = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: " + c + " " + c +
                                 " " + c + "\nencoding: raw\n\n";
        std::FILE* f = std::fopen(path, "wb");
        if (!f || std::fwrite(head.data(), 1, head.size(), f) != head.size() ||
            std::fwrite(data.data(), 1, data.size(), f) != data.size() || std::fclose(f) != 0) {
            std::fprintf(stderr, "gen_rm_series: %s: cannot write\n", path);
            return 1;
        }
        total += head.size() + data.size();
    }
    std::printf("%llu\n", (unsigned long long)total);
    return 0;
}
