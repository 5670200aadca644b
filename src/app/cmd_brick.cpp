// `vmdsm brick INPUT -o OUTPUT.vmdsm`: imports a volume file into a bricked dataset, out of core
// (volume/bricker.h, volume/importers/importers.h). A progress bar goes to stderr when stderr is
// a terminal; nothing but errors and the final summary otherwise (and not even the summary with
// --quiet).
#include <fcntl.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "app/commands.h"
#include "base/fd_io.h"
#include "base/format.h"
#include "volume/bricker.h"
#include "volume/importers/importers.h"
#include "volume/series_bricker.h"
#include "volume/series_inputs.h"

namespace vmdsm::app {

namespace {

struct BrickArgs {
    std::vector<std::string> inputs;
    std::string output, timesteps, format = "auto", type, endian, memory = "1G", array;
    std::vector<uint64_t> dims, levels;
    std::vector<double> spacing;
    uint64_t skip = 0;
    unsigned threads = 0;
    double nanTo = 0;
    bool quiet = false;
};

std::string commandLine() {
    std::string out;
    int fd = ::open("/proc/self/cmdline", O_RDONLY | O_CLOEXEC);
    if (fd < 0) return out;
    out.resize(8192);  // enough of a command line for the provenance
    auto n = base::readUpTo(fd, out.data(), out.size(), "/proc/self/cmdline");
    ::close(fd);
    out.resize(n.ok() ? *n : 0);
    while (!out.empty() && out.back() == '\0') out.pop_back();
    for (char& c : out)
        if (c == '\0') c = ' ';
    return out;
}

// Resident bytes of this process now (/proc/self/statm), 0 if unknown: the code and the shared
// libraries already touched, which the memory bound has to include.
uint64_t residentBytes() {
    std::FILE* f = std::fopen("/proc/self/statm", "r");
    if (!f) return 0;
    unsigned long long size = 0, resident = 0;
    const int n = std::fscanf(f, "%llu %llu", &size, &resident);
    std::fclose(f);
    return n == 2 ? resident * uint64_t(::sysconf(_SC_PAGESIZE)) : 0;
}

using base::formatBytes;

// Redraws at most ten times a second; erases itself at the end.
class ProgressBar {
public:
    explicit ProgressBar(bool enabled) : on_(enabled), start_(std::chrono::steady_clock::now()) {}
    ~ProgressBar() { clear(); }
    void update(const volume::BrickProgress& p) {
        if (!on_) return;
        const double secs =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
        if (p.phase == volume::BrickProgress::Phase::kFlushing) {
            std::fprintf(stderr, "\r\033[Kbricked %s in %.1f s; flushing to disk ...",
                         formatBytes(double(p.total)).c_str(), secs);
            std::fflush(stderr);
            drawn_ = true;
            return;
        }
        const double f = p.total ? double(p.done) / double(p.total) : 1.0;
        const int width = 30, fill = int(f * width);
        std::string bar(size_t(fill), '=');
        if (fill < width) bar += '>' + std::string(size_t(width - fill - 1), ' ');
        const double rate = secs > 0 ? double(p.done) / secs : 0;
        const double eta = rate > 0 ? double(p.total - p.done) / rate : 0;
        std::fprintf(stderr, "\r\033[K[%s] %3.0f%%  %s / %s  %.0f MB/s  ETA %.0f s", bar.c_str(),
                     100 * f, formatBytes(double(p.done)).c_str(),
                     formatBytes(double(p.total)).c_str(), rate / 1e6, eta);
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

// A time series: every step bricked (volume/series_bricker.h) under one progress bar.
template <typename Error>
int runSeries(const BrickArgs& a, const std::vector<volume::SeriesStepSource>& steps,
              const volume::BrickerOptions& opt, ProgressBar& bar, uint64_t memory,
              const Error& error) {
    auto r = volume::brickSeries(steps, a.output, opt);
    bar.clear();
    if (!r) return error(r.message());
    if (a.quiet) return 0;
    const auto& h = r->steps.front().header;
    double lo = h.valueMin, hi = h.valueMax;
    uint64_t bytes = 0, mapped = 0;
    for (const auto& s : r->steps) {
        lo = std::min(lo, s.header.valueMin);
        hi = std::max(hi, s.header.valueMax);
        bytes += s.header.fileBytes;
        mapped += s.nonFiniteMapped;
    }
    const double mbs = r->seconds > 0 ? double(steps.front().source.dataBytes()) *
                                            double(steps.size()) / r->seconds / 1e6
                                      : 0;
    std::printf("%s: %zu timesteps (%d..%d) of %llu x %llu x %llu %s, value range [%g, %g], %zu "
                "files of %s in all, %.2f s (%.0f MB/s of voxels), %u step%s at a time, memory "
                "plan %s of %s\n",
                a.output.c_str(), steps.size(), steps.front().timestep, steps.back().timestep,
                (unsigned long long)h.dims[0], (unsigned long long)h.dims[1],
                (unsigned long long)h.dims[2],
                std::string(volume::voxelTypeName(h.voxelType)).c_str(), lo, hi, r->files.size(),
                formatBytes(double(bytes)).c_str(), r->seconds, mbs, r->concurrent,
                r->concurrent == 1 ? "" : "s", formatBytes(double(r->planBytes)).c_str(),
                formatBytes(double(memory)).c_str());
    if (opt.nanTo && mapped > 0)
        std::fprintf(stderr, "vmdsm brick: %llu NaN/Inf voxels stored as %g\n",
                     (unsigned long long)mapped, double(*opt.nanTo));
    return 0;
}

int runBrick(const BrickArgs& a, bool nanToGiven) {
    auto error = [](const std::string& msg) {
        std::fprintf(stderr, "vmdsm brick: error: %s\n", msg.c_str());
        return 1;
    };
    // A file-size limit should end in a clear "File too large", not a silent SIGXFSZ death.
    std::signal(SIGXFSZ, SIG_IGN);

    auto format = volume::parseInputFormat(a.format);
    if (!format) return error("unknown --format '" + a.format + "'");
    const bool rawFlags = !a.dims.empty() || !a.type.empty() || !a.endian.empty() || a.skip > 0;
    std::optional<volume::RawParams> raw;
    if (rawFlags || *format == volume::InputFormat::kRaw) {
        if (a.dims.size() != 3 || a.type.empty())
            return error(a.inputs[0] + ": raw input needs --dims X Y Z and --type " +
                         "uint8|uint16|int16|float32");
        volume::RawParams p;
        p.dims = {a.dims[0], a.dims[1], a.dims[2]};
        auto t = volume::parseSampleType(a.type);
        if (!t) return error("unknown --type '" + a.type + "'");
        p.type = *t;
        p.byteOrder = a.endian == "big" ? volume::ByteOrder::kBig : volume::ByteOrder::kLittle;
        p.skip = a.skip;
        raw = p;
    }
    auto memory = base::parseBytes(a.memory);
    if (!memory || *memory == 0) return error("--memory '" + a.memory + "' is not a size (e.g. 1G, 512M)");

    std::error_code ec;

    auto series = volume::expandSeriesInputs(a.inputs, a.timesteps);
    if (!series) return error(series.message());
    const std::string& input = series->empty() ? a.inputs[0] : series->front().path;
    if (series->empty() && std::filesystem::exists(a.output, ec) &&
        std::filesystem::exists(input, ec) && std::filesystem::equivalent(input, a.output, ec))
        return error(a.output + ": the output would overwrite the input");
    std::vector<volume::SeriesStepSource> steps;
    for (const volume::SeriesInput& in : *series) {
        if (std::filesystem::exists(a.output, ec) &&
            std::filesystem::equivalent(in.path, a.output, ec))
            return error(a.output + ": the output would overwrite the input " + in.path);
        auto s = volume::importVolume(in.path, *format, raw, volume::ImportOptions{a.array});
        if (!s) return error(s.message() + " (timestep " + std::to_string(in.timestep) + ")");
        if (s->timesteps > 1)
            return error(in.path + ": a 4-D file (" + std::to_string(s->timesteps) +
                         " volumes) in a list of timesteps; brick it alone");
        steps.push_back({std::move(*s), in.timestep});
    }
    auto src = series->empty()
                   ? volume::importVolume(input, *format, raw, volume::ImportOptions{a.array})
                   : Result<volume::ImportSource>(steps.front().source);
    if (!src) return error(src.message());
    // A 4-D file (NIfTI dim[4] > 1, NRRD with a time axis) is a series of its volumes.
    if (series->empty() && src->timesteps > 1) {
        std::vector<int> ts;
        if (!a.timesteps.empty()) {
            auto r = volume::parseTimesteps(a.timesteps);
            if (!r) return error(r.message());
            if (r->size() != src->timesteps)
                return error(input + ": --timesteps " + a.timesteps + " gives " +
                             std::to_string(r->size()) + " timesteps for the file's " +
                             std::to_string(src->timesteps) + " volumes");
            ts = std::move(*r);
        }
        for (uint64_t t = 0; t < src->timesteps; ++t) {
            auto v = volume::volumeOf(*src, t);
            if (!v) return error(v.message());
            steps.push_back({std::move(*v), ts.empty() ? int(t) : ts[t]});
        }
        src = steps.front().source;
    } else if (series->empty() && !a.timesteps.empty()) {
        return error(input + ": --timesteps needs a printf pattern (sim_%04d.nrrd), as many "
                     "inputs as timesteps, or a 4-D file");
    }

    volume::BrickerOptions opt;
    if (!a.levels.empty()) {
        if (a.levels.size() != 3) return error("--brick-levels needs three numbers n m o");
        opt.shape = volume::BrickShape{uint32_t(a.levels[0]), uint32_t(a.levels[1]),
                                       uint32_t(a.levels[2])};
        for (uint64_t l : a.levels)
            if (l < 1 || l > 64) return error("--brick-levels: each factor must be 1..64");
    }
    if (!a.spacing.empty()) opt.spacing = std::array<double, 3>{a.spacing[0], a.spacing[1], a.spacing[2]};
    opt.memoryBytes = *memory;
    // The program as loaded, plus slack for pages of code and libraries touched later.
    opt.programBytes = residentBytes() + (uint64_t(16) << 20);
    opt.threads = a.threads;
    if (nanToGiven) opt.nanTo = float(a.nanTo);
    opt.provenance["command"] = commandLine();

    const bool tty = ::isatty(STDERR_FILENO) == 1;
    ProgressBar bar(tty && !a.quiet);
    if (!a.quiet) {
        for (const std::string& w : src->warnings)
            std::fprintf(stderr, "vmdsm brick: warning: %s: %s\n", input.c_str(), w.c_str());
        if (tty) std::fprintf(stderr, "%s: %s%s\n", input.c_str(), src->describe().c_str(),
                              steps.empty() ? "" : (" (timestep " + std::to_string(
                                  steps.front().timestep) + " of " + std::to_string(steps.size()) +
                                  " timesteps)").c_str());
    }
    opt.progress = [&](const volume::BrickProgress& p) { bar.update(p); };
    if (!steps.empty()) return runSeries(a, steps, opt, bar, *memory, error);
    auto r = volume::brickVolume(*src, a.output, opt);
    bar.clear();
    if (!r) return error(r.message());
    if (!a.quiet) {
        const auto& h = r->header;
        const double mbs = r->seconds > 0 ? double(src->dataBytes()) / r->seconds / 1e6 : 0;
        std::printf("%s: %llu x %llu x %llu %s, value range [%g, %g], %s, %.2f s (%.0f MB/s of "
                    "voxels), %u threads, memory plan %s of %s (%u slab buffer%s)\n",
                    a.output.c_str(), (unsigned long long)h.dims[0],
                    (unsigned long long)h.dims[1], (unsigned long long)h.dims[2],
                    std::string(volume::voxelTypeName(h.voxelType)).c_str(), h.valueMin,
                    h.valueMax, formatBytes(double(h.fileBytes)).c_str(), r->seconds, mbs,
                    r->threads, formatBytes(double(r->plan.totalBytes())).c_str(),
                    formatBytes(double(*memory)).c_str(), r->plan.slabBuffers, r->plan.slabBuffers == 1 ? "" : "s");
        if (nanToGiven && r->nonFiniteMapped > 0)
            std::fprintf(stderr, "vmdsm brick: %llu NaN/Inf voxels stored as %g\n",
                         (unsigned long long)r->nonFiniteMapped, a.nanTo);
    }
    return 0;
}

}  // namespace

void addBrickCommand(CLI::App& app, int& exitCode) {
    auto* cmd = app.add_subcommand(
        "brick",
        "Import a volume (raw, NRRD, MetaImage, NIfTI-1, VTK legacy, MRC/CCP4, TIFF stack, VTK XML, HDF5, DICOM) into a "
        "bricked dataset, out of core and multi-threaded");
    auto a = std::make_shared<BrickArgs>();
    cmd->add_option("INPUT", a->inputs,
                    "Input volume file (or a directory of TIFF or DICOM slices, or a DICOMDIR); "
                    "several files, a quoted glob ('sim_*.nrrd') or a printf pattern "
                    "(sim_%04d.nrrd with --timesteps) make a time series")
        ->required();
    cmd->add_option("--timesteps", a->timesteps,
                    "Time series: FIRST:LAST[:STEP] (LAST included), the timesteps a printf "
                    "pattern's %d takes; with several inputs, their timesteps (default 0, 1, ...)");
    cmd->add_option("-o,--output", a->output, "Output bricked dataset (.vmdsm)")->required();
    cmd->add_option("--format", a->format, "Input format (default: from the name, else the contents)")
        ->check(CLI::IsMember({"auto", "raw", "nrrd", "mhd", "nifti", "vtk", "mrc", "tiff", "vti",
                               "hdf5", "dicom"}));
    cmd->add_option("--array", a->array,
                    "VTK XML: the PointData array to read (default: the Scalars attribute, else "
                    "the first one-component array); HDF5: the dataset path (or FILE.h5:/path); DICOM: the series "
                    "(SeriesInstanceUID or SeriesNumber) when there are several");
    cmd->add_option("--dims", a->dims, "Raw input: X Y Z (x fastest in the file)")->expected(3);
    cmd->add_option("--type", a->type,
                    "Raw input: voxel type uint8|uint16|int16|float32 (also int8, int32, uint32, "
                    "float64, converted)");
    cmd->add_option("--endian", a->endian, "Raw input: byte order (default little)")
        ->check(CLI::IsMember({"little", "big"}));
    cmd->add_option("--skip", a->skip, "Raw input: bytes before the first voxel (decompressed "
                                       "bytes for .gz)");
    cmd->add_option("--brick-levels", a->levels,
                    "Brick factors n m o: level-1 edge n voxels, level-2 m, level-3 o (default 4 4 2)")
        ->expected(3);
    cmd->add_option("--spacing", a->spacing, "Voxel spacing SX SY SZ (overrides the header)")
        ->expected(3);
    cmd->add_option("--memory", a->memory,
                    "Memory bound for the whole process, e.g. 512M, 2G (default 1G)");
    cmd->add_option("--threads", a->threads, "Bricking threads (default: one per core)");
    auto* nan = cmd->add_option("--nan-to", a->nanTo,
                                "Store NaN/Inf float voxels as this value (default: refuse them)");
    cmd->add_flag("-q,--quiet", a->quiet, "Print nothing but errors (no summary, no progress bar)");
    cmd->footer(
        "Formats (docs/formats.md): raw (.raw .bin .dat; needs --dims and --type), NRRD (.nrrd "
        ".nhdr; raw, gzip, ascii encodings), MetaImage (.mhd .mha), NIfTI-1 (.nii .nii.gz "
        ".hdr/.img), VTK legacy structured points (.vtk), MRC/CCP4 (.mrc .map .ccp4), TIFF stacks "
        "(.tif .tiff: a multi-page file, or a directory of one-page files taken in natural name "
        "order; 8/16/32-bit integer or float grey-scale), VTK XML image data (.vti: ascii, base64 "
        "or appended raw/base64 arrays, zlib-compressed or not; --array picks the array), HDF5 (.h5 "
        ".hdf5: a 3-D dataset named as FILE.h5:/group/dataset or with --array, contiguous or "
        "chunked and compressed), DICOM series (a directory of one series' slices or a DICOMDIR; "
        "ordered by ImagePositionPatient, rescale applied, any transfer syntax DCMTK decodes); raw, NIfTI and MRC files may be gzipped "
        "whole (.gz). The format comes from the name, else from the first bytes.\n"
        "Memory: --memory bounds the whole process (default 1G, suffixes K M G T), whatever the "
        "input size; the bricker says before it writes anything if the bound is too small.\n"
        "Output: written as OUTPUT.tmp-PID-N and renamed when complete, so a failed or "
        "interrupted run leaves nothing that reads as valid. A time series writes one dataset per "
        "timestep (OUTPUT without .vmdsm, then .tNNNN.vmdsm) and OUTPUT as its manifest, last "
        "(docs/formats.md, \"Time series\"). A progress bar is drawn on stderr "
        "only when it is a terminal. Errors name the file and the reason; exit status 1.\n"
        "Examples:\n"
        "  vmdsm brick bonsai.nii.gz -o bonsai.vmdsm\n"
        "  vmdsm brick chest.raw.gz --dims 256 256 133 --type uint8 -o chest.vmdsm\n"
        "  vmdsm brick head.raw --dims 64 64 93 --type int16 --endian big --spacing 3.2 3.2 1.5 "
        "-o head.vmdsm\n"
        "  vmdsm brick density.mrc --nan-to 0 --memory 256M --threads 4 -o density.vmdsm\n"
        "  vmdsm brick slices/ --spacing 0.5 0.5 2 -o stack.vmdsm   (a directory of .tif files)\n"
        "  vmdsm brick sim.h5:/fields/density -o density.vmdsm\n"
        "  vmdsm brick sim_%04d.nrrd --timesteps 0:270:10 -o sim.vmdsm   (a time series: "
        "sim.t0000.vmdsm ... and the manifest sim.vmdsm)\n"
        "See docs/bricking.md for how it works and what it costs.");
    cmd->callback([a, nan, &exitCode] { exitCode = runBrick(*a, nan->count() > 0); });
}

}  // namespace vmdsm::app
