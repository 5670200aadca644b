// `vmdsm gen [KIND] -o OUT.vmdsm`: computes a procedural volume brick by brick (volume/procedural.h)
// and writes it as a bricked dataset (volume/generate.h), in parallel. A progress bar goes to
// stderr when stderr is a terminal; nothing but errors and the one-line summary otherwise (not
// even that with --quiet). `--stats` also prints the isosurface complexity measures of
// volume/iso_complexity.h (docs/generators.md); without -o it generates in memory only.
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "app/commands.h"
#include "base/format.h"
#include "app/deprecated_alias.h"
#include "volume/bricked_volume.h"
#include "volume/generate.h"
#include "volume/iso_complexity.h"
#include "volume/procedural.h"

namespace vmdsm::app {

namespace {

struct GenArgs {
    std::string kind = "rm", output, type;
    std::vector<uint64_t> dims, levels;
    uint64_t size = 0;  // --cube
    int timestep = volume::kMaxTimestep;
    uint64_t seed = 1;
    unsigned threads = 0;
    std::optional<double> radius, minorRadius, scale, offset, isovalue;
    bool quiet = false, stats = false, json = false;
};

constexpr uint64_t kMaxInMemoryStatsBytes = uint64_t(4) << 30;

using base::formatBytes;

double secondsSince(std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

// Redraws on each call (the generator calls about ten times a second); erases itself at the end.
class ProgressBar {
public:
    explicit ProgressBar(bool enabled) : on_(enabled), start_(std::chrono::steady_clock::now()) {}
    ~ProgressBar() { clear(); }
    void update(const char* phase, uint64_t done, uint64_t total) {
        if (!on_) return;
        const double secs = secondsSince(start_);
        const double f = total ? double(done) / double(total) : 1.0;
        const int width = 30, fill = int(f * width);
        std::string bar(size_t(fill), '=');
        if (fill < width) bar += '>' + std::string(size_t(width - fill - 1), ' ');
        std::fprintf(stderr, "\r\033[K%-10s [%s] %3.0f%%  %llu / %llu  %.1f s", phase, bar.c_str(),
                     100 * f, (unsigned long long)done, (unsigned long long)total, secs);
        std::fflush(stderr);
        drawn_ = true;
    }
    void clear() {
        if (on_ && drawn_) {
            std::fprintf(stderr, "\r\033[K");
            std::fflush(stderr);
            drawn_ = false;
        }
    }

private:
    bool on_, drawn_ = false;
    std::chrono::steady_clock::time_point start_;
};

void printStats(const volume::IsoComplexity& c, bool json) {
    if (json) {
        std::printf("%s\n", c.toJson().dump(2).c_str());
        return;
    }
    auto pct = [](uint64_t a, uint64_t b) { return b ? 100.0 * double(a) / double(b) : 0.0; };
    std::printf("isovalue             %g\n", c.isovalue);
    std::printf("crossing cells       %llu of %llu (%.3f per (y,z) column)\n",
                (unsigned long long)c.crossingCells, (unsigned long long)c.cells,
                c.columns ? double(c.crossingCells) / double(c.columns) : 0.0);
    std::printf("column crossings     %.3f per (y,z) column along x\n", c.crossingsPerColumn());
    std::printf("active macrocells    %llu of %llu (%.2f%%)\n", (unsigned long long)c.activeMacrocells,
                (unsigned long long)c.macrocells, pct(c.activeMacrocells, c.macrocells));
    std::printf("surface bricks       %llu of %llu (%.2f%%)\n", (unsigned long long)c.surfaceBricks,
                (unsigned long long)c.bricks, pct(c.surfaceBricks, c.bricks));
    std::printf("ray proxy            %.3f brick accesses per ray, %.2f active macrocells per ray, "
                "%.1f%% of %llu rays hit\n",
                c.accessesPerRay(),
                c.rays ? double(c.rayActiveMacrocells) / double(c.rays) : 0.0,
                pct(c.raysHit, c.rays), (unsigned long long)c.rays);
}

int runGen(const GenArgs& a) {
    auto error = [](const std::string& msg) {
        std::fprintf(stderr, "vmdsm gen: error: %s\n", msg.c_str());
        return 1;
    };
    if (a.output.empty() && !a.stats)
        return error("no output file: give -o OUT.vmdsm (or --stats to only measure)");
    volume::GenSpec spec;
    auto kind = volume::GenSpec::canonicalKind(a.kind);
    if (!kind) {
        std::string list;
        for (const auto& k : volume::GenSpec::kinds()) list += (list.empty() ? "" : ", ") + k;
        return error("unknown kind '" + a.kind + "' (known: " + list + ", ml)");
    }
    spec.kind = *kind;
    if (a.size) spec.dims = {a.size, a.size, a.size};
    if (a.dims.size() == 3) spec.dims = {a.dims[0], a.dims[1], a.dims[2]};
    spec.type = spec.kind == "marschner-lobb" ? volume::VoxelType::kFloat32 : volume::VoxelType::kUint8;
    if (!a.type.empty()) {
        auto t = volume::parseVoxelType(a.type);
        if (!t) return error("unknown voxel type '" + a.type + "' (uint8, uint16, int16, float32)");
        spec.type = *t;
    }
    if (a.levels.size() == 3) {
        for (uint64_t f : a.levels)
            if (f < 1 || f > 64)
                return error("--brick-levels: factor " + std::to_string(f) + " outside 1..64");
        spec.shape = {uint32_t(a.levels[0]), uint32_t(a.levels[1]), uint32_t(a.levels[2])};
    }
    if (a.timestep < 0 || a.timestep > volume::kMaxTimestep)
        return error("--timestep " + std::to_string(a.timestep) + " outside 0.." +
                     std::to_string(volume::kMaxTimestep));
    spec.timestep = a.timestep;
    spec.seed = a.seed;
    const bool distance = spec.kind == "sphere" || spec.kind == "torus";
    if (!distance && (a.radius || a.minorRadius || a.scale || a.offset))
        return error("--radius, --minor-radius, --scale and --offset apply to sphere and torus only");
    if (spec.kind == "sphere" && a.minorRadius) return error("--minor-radius applies to torus only");
    spec.radius = a.radius;
    spec.minorRadius = a.minorRadius;
    spec.scale = a.scale;
    spec.offset = a.offset;

    auto vol = volume::ProceduralVolume::create(spec);
    if (!vol) return error(vol.message());
    const volume::ProceduralVolume& v = **vol;
    const volume::BrickLayout& l = v.layout();
    const unsigned threads =
        a.threads ? a.threads : std::max(1u, std::thread::hardware_concurrency());
    const bool tty = ::isatty(STDERR_FILENO) == 1;
    ProgressBar bar(tty && !a.quiet);
    const auto start = std::chrono::steady_clock::now();

    std::optional<volume::BrickedVolume> file;
    std::vector<uint8_t> memory;
    volume::MacrocellGrid memoryGrid;
    if (!a.output.empty()) {
        volume::GenerateOptions opt;
        opt.threads = threads;
        opt.extraProvenance = {{"source", "procedural"}, {"command", volume::genCommandLine(v.spec())}};
        opt.progress = [&](const char* phase, uint64_t d, uint64_t n) { bar.update(phase, d, n); };
        auto h = volume::generateDataset(v, a.output, opt);
        bar.clear();
        if (!h) return error(h.message());
        const double secs = secondsSince(start);
        if (!a.quiet)
            std::fprintf(stderr,
                         "vmdsm gen: wrote %s: %s %llu x %llu x %llu %s, %llu bricks, values "
                         "[%g, %g], %s in %.2f s (%.0f MB/s), %u threads\n",
                         a.output.c_str(), spec.kind.c_str(), (unsigned long long)spec.dims[0],
                         (unsigned long long)spec.dims[1], (unsigned long long)spec.dims[2],
                         std::string(volume::voxelTypeName(spec.type)).c_str(),
                         (unsigned long long)l.numBricks(), h->valueMin, h->valueMax,
                         formatBytes(double(h->fileBytes)).c_str(), secs,
                         double(h->dataBytes) / secs / 1e6, threads);
        if (a.stats) {
            auto f = volume::BrickedVolume::open(a.output);
            if (!f) return error(f.message());
            file.emplace(std::move(f).value());
        }
    } else {
        if (l.totalBytes() > kMaxInMemoryStatsBytes)
            return error("--stats without -o keeps the volume in memory, and " +
                         formatBytes(double(l.totalBytes())) + " is more than the " +
                         formatBytes(double(kMaxInMemoryStatsBytes)) +
                         " allowed: give -o OUT.vmdsm");
        memory.resize(l.totalBytes());
        std::atomic<uint64_t> next{0}, done{0};
        auto work = [&] {
            for (uint64_t b; (b = next.fetch_add(1)) < l.numBricks();) {
                v.fillBrick(b, memory.data() + b * l.bytesPerBrick());
                done.fetch_add(1);
            }
        };
        std::vector<std::thread> pool;
        for (unsigned t = 0; t < threads; ++t) pool.emplace_back(work);
        while (done.load() < l.numBricks()) {
            bar.update("bricks", done.load(), l.numBricks());
            std::this_thread::sleep_for(std::chrono::milliseconds(100));
        }
        for (auto& t : pool) t.join();
        bar.clear();
        memoryGrid = volume::MacrocellGrid::build(l, memory.data(), {}, threads);
    }
    if (a.stats) {
        volume::ComplexityOptions o;
        o.isovalue = a.isovalue.value_or(v.defaultIsovalue());
        o.threads = threads;
        const void* data = file ? static_cast<const void*>(file->data()) : memory.data();
        const volume::MacrocellGrid& g = file ? file->macrocells() : memoryGrid;
        const auto c = volume::measureIsoComplexity(l, data, g, o);
        if (!a.json)
            std::printf("%s %llu x %llu x %llu %s, timestep %d, seed %llu\n", spec.kind.c_str(),
                        (unsigned long long)spec.dims[0], (unsigned long long)spec.dims[1],
                        (unsigned long long)spec.dims[2],
                        std::string(volume::voxelTypeName(spec.type)).c_str(), spec.timestep,
                        (unsigned long long)spec.seed);
        printStats(c, a.json);
    }
    return 0;
}

}  // namespace

void addGenCommand(CLI::App& app, int& exitCode) {
    auto* cmd = app.add_subcommand(
        "gen",
        "Generate a procedural volume brick by brick into a bricked dataset: rm (a "
        "Richtmyer-Meshkov-like mixing layer, --timestep 0..270), sphere, torus, marschner-lobb "
        "(ml). See docs/generators.md");
    auto a = std::make_shared<GenArgs>();
    cmd->add_option("KIND", a->kind, "rm | sphere | torus | marschner-lobb (ml)")
        ->capture_default_str();
    cmd->add_option("-o,--output", a->output, "Output dataset (.vmdsm)");
    auto* dims = cmd->add_option("--dims", a->dims,
                                 "Dimensions X Y Z (rm: the interface is normal to x, the "
                                 "paper's 1920 axis)")
                     ->expected(3);
    cmd->add_option("--cube", a->size, "A cube of N^3 voxels (default 256)")->excludes(dims);
    deprecateAlias(cmd->add_option("--size", a->size)->excludes(dims), "gen", "--cube");
    cmd->add_option("--type", a->type,
                    "Voxel type: uint8, uint16, int16, float32 (default uint8; float32 for "
                    "marschner-lobb)");
    cmd->add_option("--timestep", a->timestep, "rm: time step 0 (near planar) .. 270 (turbulent)")
        ->capture_default_str();
    cmd->add_option("--seed", a->seed, "rm: noise seed")->capture_default_str();
    cmd->add_option("--brick-levels", a->levels,
                    "Brick factors n m o: level-1 edge n voxels, level-2 m level-1 bricks, level-3 "
                    "o level-2 bricks (default 4 4 2 = 32^3 voxel bricks)")
        ->expected(3);
    cmd->add_option("--threads", a->threads, "Generator threads (default: one per core)");
    cmd->add_option("--radius", a->radius,
                    "sphere radius / torus major radius, voxels (default 0.375 / 0.3 of the "
                    "smallest extent)");
    cmd->add_option("--minor-radius", a->minorRadius, "torus tube radius, voxels (default 0.1 of "
                                                      "the smallest extent)");
    cmd->add_option("--scale", a->scale,
                    "sphere/torus: stored value per voxel of distance (default 4 for uint8, 256 "
                    "for 16-bit, 1 for float32)");
    cmd->add_option("--offset", a->offset,
                    "sphere/torus: stored value on the surface of --radius (default 128, 32768 "
                    "for uint16, 0 otherwise)");
    cmd->add_flag("--stats", a->stats,
                  "Also print isosurface complexity measures (without -o: in memory only)");
    cmd->add_option("--isovalue", a->isovalue, "Isovalue for --stats (default: the kind's own)");
    cmd->add_flag("--json", a->json, "Print --stats as JSON (implies --stats)");
    cmd->add_flag("-q,--quiet", a->quiet, "Print nothing but errors (and --stats)");
    cmd->footer(
        "Kinds (docs/generators.md): rm, the stand-in for the paper's Richtmyer-Meshkov data "
        "(1920 x 2048 x 2048 uint8 at full size): a near-planar interface at --timestep 0, a "
        "turbulent multi-scale mixing layer at 270, deterministic for a --seed; sphere and torus, "
        "truncated signed distances; marschner-lobb (ml), f_M = 6, alpha = 0.25 on [-1,1]^3. "
        "Bricks are computed independently, so the bytes do not depend on --threads.\n"
        "Output: written under a temporary name and renamed when complete; a progress bar on "
        "stderr only when it is a terminal. Errors name the flag or file and the reason; exit "
        "status 1.\n"
        "Examples:\n"
        "  vmdsm gen rm --cube 256 --timestep 270 -o rm.vmdsm\n"
        "  vmdsm gen rm --dims 1920 2048 2048 --timestep 0 -o /big/rm-t0.vmdsm\n"
        "  vmdsm gen sphere --cube 128 --type float32 --radius 40 -o sphere.vmdsm\n"
        "  vmdsm gen ml --cube 41 -o ml.vmdsm\n"
        "  vmdsm gen rm --cube 256 --timestep 90 --stats     (complexity measures, in memory)");
    cmd->callback([a, &exitCode] {
        if (a->json) a->stats = true;
        exitCode = runGen(*a);
    });
}

}  // namespace vmdsm::app
