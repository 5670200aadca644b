#include "python/make.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <pybind11/stl.h>

#include "base/format.h"
#include "python/errors.h"
#include "volume/bricker.h"
#include "volume/generate.h"
#include "volume/importers/importers.h"
#include "volume/procedural.h"

namespace vmdsm::python {

namespace py = pybind11;

namespace {

unsigned threadCount(int64_t threads) {
    if (threads < 0 || threads > 1024)
        raiseValue("threads: " + std::to_string(threads) + " is outside 1..1024");
    return threads > 0 ? unsigned(threads) : std::max(1u, std::thread::hardware_concurrency());
}

volume::BrickShape brickShape(const std::vector<int64_t>& levels) {
    if (levels.size() != 3)
        raiseValue("brick_levels: needs three factors (n, m, o), got " +
                   std::to_string(levels.size()));
    for (int64_t f : levels)
        if (f < 1 || f > 64)
            raiseValue("brick_levels: factor " + std::to_string(f) + " is outside 1..64");
    return {uint32_t(levels[0]), uint32_t(levels[1]), uint32_t(levels[2])};
}

volume::Dims3 dims3(const std::vector<int64_t>& dims, const char* name) {
    if (dims.size() != 3)
        raiseValue(std::string(name) + ": needs three sizes (x, y, z), got " +
                   std::to_string(dims.size()));
    for (int64_t d : dims)
        if (d < 1)
            raiseValue(std::string(name) + ": " + std::to_string(d) + " is not a positive size");
    return {uint64_t(dims[0]), uint64_t(dims[1]), uint64_t(dims[2])};
}

std::optional<double> finite(std::optional<double> v, const char* name) {
    if (v && !std::isfinite(*v)) raiseValue(std::string(name) + ": must be finite");
    return v;
}

void gen(const std::string& kindName, const std::string& output, const std::vector<int64_t>& dims,
         const std::optional<std::string>& type, int64_t timestep, int64_t seed,
         const std::optional<std::vector<int64_t>>& levels, int64_t threads,
         std::optional<double> radius, std::optional<double> minorRadius,
         std::optional<double> scale, std::optional<double> offset) {
    if (output.empty()) raiseValue("output: an empty path");
    volume::GenSpec spec;
    auto kind = volume::GenSpec::canonicalKind(kindName);
    if (!kind) {
        std::string list;
        for (const auto& k : volume::GenSpec::kinds()) list += (list.empty() ? "" : ", ") + k;
        raiseValue("kind: unknown kind '" + kindName + "' (known: " + list + ", ml)");
    }
    spec.kind = *kind;
    spec.dims = dims3(dims, "dims");
    spec.type = spec.kind == "marschner-lobb" ? volume::VoxelType::kFloat32
                                               : volume::VoxelType::kUint8;
    if (type) {
        auto t = volume::parseVoxelType(*type);
        if (!t)
            raiseValue("type: unknown voxel type '" + *type + "' (uint8, uint16, int16, float32)");
        spec.type = *t;
    }
    if (levels) spec.shape = brickShape(*levels);
    if (timestep < 0 || timestep > volume::kMaxTimestep)
        raiseValue("timestep: " + std::to_string(timestep) + " is outside 0.." +
                   std::to_string(volume::kMaxTimestep));
    if (seed < 0) raiseValue("seed: " + std::to_string(seed) + " is negative");
    spec.timestep = int(timestep);
    spec.seed = uint64_t(seed);
    const bool distance = spec.kind == "sphere" || spec.kind == "torus";
    if (!distance && (radius || minorRadius || scale || offset))
        raiseValue("radius, minor_radius, scale and offset apply to sphere and torus only");
    if (spec.kind == "sphere" && minorRadius) raiseValue("minor_radius: applies to torus only");
    spec.radius = finite(radius, "radius");
    spec.minorRadius = finite(minorRadius, "minor_radius");
    spec.scale = finite(scale, "scale");
    spec.offset = finite(offset, "offset");
    const unsigned n = threadCount(threads);

    // create() only checks the spec (sizes against the limits, radii): what it refuses is the
    // caller's value, vmdsm.InvalidArgument; what generateDataset refuses is the file's.
    auto vol = volume::ProceduralVolume::create(spec);
    if (!vol) raiseInvalid(vol.error());
    Result<volume::VolumeHeader> header = fail("not generated");
    {
        py::gil_scoped_release unlocked;
        volume::GenerateOptions opt;
        opt.threads = n;
        opt.extraProvenance = {{"source", "procedural"},
                               {"command", volume::genCommandLine((*vol)->spec())}};
        header = volume::generateDataset(**vol, output, opt);
    }
    if (!header) raise(header.error());
}

// Resident bytes of this process now (/proc/self/statm), 0 if unknown: the interpreter and the
// libraries it loaded count against the bricker's memory bound (as in app/cmd_brick.cpp).
uint64_t residentBytes() {
    std::FILE* f = std::fopen("/proc/self/statm", "r");
    if (!f) return 0;
    unsigned long long size = 0, resident = 0;
    const int n = std::fscanf(f, "%llu %llu", &size, &resident);
    std::fclose(f);
    return n == 2 ? resident * uint64_t(::sysconf(_SC_PAGESIZE)) : 0;
}

py::dict brick(const std::string& input, const std::string& output, const std::string& formatName,
               const std::string& array, const std::optional<std::vector<int64_t>>& dims,
               const std::optional<std::string>& type, const std::string& endian, int64_t skip,
               const std::optional<std::vector<int64_t>>& levels,
               const std::optional<std::vector<double>>& spacing, int64_t memory,
               int64_t threads, std::optional<double> nanTo, const std::string& command) {
    if (input.empty()) raiseValue("input: an empty path");
    if (output.empty()) raiseValue("output: an empty path");
    auto format = volume::parseInputFormat(formatName);
    if (!format)
        raiseValue("format: unknown format '" + formatName +
                   "' (auto, raw, nrrd, mhd, nifti, vtk, mrc, tiff, vti, hdf5, dicom)");
    if (endian != "" && endian != "little" && endian != "big")
        raiseValue("endian: '" + endian + "' is neither 'little' nor 'big'");
    if (skip < 0) raiseValue("skip: " + std::to_string(skip) + " is negative");
    const bool rawArgs = dims || type || !endian.empty() || skip > 0;
    std::optional<volume::RawParams> raw;
    if (rawArgs || *format == volume::InputFormat::kRaw) {
        if (!dims || !type)
            raiseValue(input + ": raw input needs dims=(x, y, z) and type='uint8'|'uint16'|"
                               "'int16'|'float32'");
        volume::RawParams p;
        p.dims = dims3(*dims, "dims");
        auto t = volume::parseSampleType(*type);
        if (!t) raiseValue("type: unknown sample type '" + *type + "'");
        p.type = *t;
        p.byteOrder = endian == "big" ? volume::ByteOrder::kBig : volume::ByteOrder::kLittle;
        p.skip = uint64_t(skip);
        raw = p;
    }
    if (memory <= 0) raiseValue("memory: " + std::to_string(memory) + " bytes is not a bound");
    volume::BrickerOptions opt;
    if (levels) opt.shape = brickShape(*levels);
    if (spacing) {
        if (spacing->size() != 3) raiseValue("spacing: needs three numbers (sx, sy, sz)");
        for (double s : *spacing)
            if (!(s > 0) || !std::isfinite(s)) raiseValue("spacing: must be positive and finite");
        opt.spacing = std::array<double, 3>{(*spacing)[0], (*spacing)[1], (*spacing)[2]};
    }
    if (nanTo && !std::isfinite(*nanTo)) raiseValue("nan_to: must be finite");
    opt.memoryBytes = uint64_t(memory);
    opt.programBytes = residentBytes() + (uint64_t(16) << 20);
    opt.threads = threadCount(threads);
    if (nanTo) opt.nanTo = float(*nanTo);
    opt.provenance["command"] = command;

    std::error_code ec;
    if (std::filesystem::exists(output, ec) && std::filesystem::exists(input, ec) &&
        std::filesystem::equivalent(input, output, ec))
        raiseValue("output: " + output + " would overwrite the input");

    Result<volume::ImportSource> src = fail("not imported");
    Result<volume::BrickReport> report = fail("not bricked");
    {
        py::gil_scoped_release unlocked;
        src = volume::importVolume(input, *format, raw, volume::ImportOptions{array});
        if (src) report = volume::brickVolume(*src, output, opt);
    }
    if (!src) raise(src.error());
    if (!report) raise(report.error());
    py::dict d;
    py::list warnings;
    for (const std::string& w : src->warnings) warnings.append(utf8(input + ": " + w));
    d["warnings"] = warnings;
    d["source"] = utf8(src->describe());
    d["seconds"] = report->seconds;
    d["threads"] = report->threads;
    d["input_bytes"] = report->inputBytes;
    d["non_finite_mapped"] = report->nonFiniteMapped;
    d["memory_plan_bytes"] = report->plan.totalBytes();
    return d;
}

}  // namespace

void bindMake(py::module_& m) {
    m.def(
        "parse_bytes",
        [](const std::string& text) {
            auto r = base::parseBytes(text);
            if (!r) raiseInvalid(r.error());
            return *r;
        },
        py::arg("text"),
        "'512M', '1.5GiB', '4096' as bytes (the --memory and --cache-bytes syntax)");
    m.def("gen", &gen, py::arg("kind"), py::arg("output"), py::arg("dims"), py::arg("type"),
          py::arg("timestep"), py::arg("seed"), py::arg("brick_levels"), py::arg("threads"),
          py::arg("radius"), py::arg("minor_radius"), py::arg("scale"), py::arg("offset"),
          "vmdsm gen: writes a procedural volume as a bricked dataset (GIL released)");
    m.def("brick", &brick, py::arg("input"), py::arg("output"), py::arg("format"),
          py::arg("array"), py::arg("dims"), py::arg("type"), py::arg("endian"), py::arg("skip"),
          py::arg("brick_levels"), py::arg("spacing"), py::arg("memory"), py::arg("threads"),
          py::arg("nan_to"), py::arg("command"),
          "vmdsm brick: imports a volume file into a bricked dataset (GIL released)");
}

}  // namespace vmdsm::python
