#include "volume/series_bricker.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <optional>
#include <thread>

#include "volume/brick_provenance.h"
#include "volume/dataset_writer.h"

namespace vmdsm::volume {

namespace fs = std::filesystem;

namespace {

std::string dimsText(const ImportSource& s) {
    return std::to_string(s.dims[0]) + " x " + std::to_string(s.dims[1]) + " x " +
           std::to_string(s.dims[2]) + " " + std::string(sampleTypeName(s.sampleType));
}

std::string who(const ImportSource& s) { return s.headerPath.empty() ? s.dataPath : s.headerPath; }

Status checkSameShape(const std::vector<SeriesStepSource>& steps, bool spacingGiven) {
    const ImportSource& a = steps[0].source;
    for (size_t i = 1; i < steps.size(); ++i) {
        const ImportSource& b = steps[i].source;
        if (b.dims != a.dims || b.sampleType != a.sampleType)
            return fail(who(b), " (timestep ", steps[i].timestep, "): ", dimsText(b), ", but ",
                        who(a), " (timestep ", steps[0].timestep, ") is ", dimsText(a),
                        "; every timestep of a series must have the same dims and type");
        if (!spacingGiven && b.spacing != a.spacing)
            return fail(who(b), " (timestep ", steps[i].timestep, "): spacing ", b.spacing[0], " ",
                        b.spacing[1], " ", b.spacing[2], ", but ", who(a), " has ", a.spacing[0],
                        " ", a.spacing[1], " ", a.spacing[2],
                        "; every timestep must have the same spacing (or give --spacing)");
        // The renderer places every step by one transform (the first step's).
        const auto dirs = [](const ImportSource& s) {
            return s.indexToWorld ? std::optional(s.indexToWorld->withSpacing({1, 1, 1}))
                                  : std::nullopt;
        };
        if (dirs(b) != dirs(a))
            return fail(who(b), " (timestep ", steps[i].timestep, "): ",
                        b.indexToWorld ? "its index-to-world transform (orientation/origin)"
                                       : "no orientation",
                        " differs from ", who(a), "'s (timestep ", steps[0].timestep,
                        "); every timestep must be placed alike in the world");
    }
    return {};
}

BrickerOptions stepOptions(const BrickerOptions& o, unsigned k, unsigned threads) {
    BrickerOptions s = o;
    s.memoryBytes = o.memoryBytes / k;
    s.programBytes = o.programBytes / k;
    s.threads = std::max(1u, threads / k);
    s.progress = nullptr;
    return s;
}

}  // namespace

std::string seriesStepPath(const std::string& manifestPath, int timestep, int lastTimestep) {
    const fs::path m(manifestPath);
    std::string stem = m.filename().string();
    if (stem.size() > 6 && stem.ends_with(".vmdsm")) stem.resize(stem.size() - 6);
    const int width = std::max(4, int(std::to_string(lastTimestep).size()));
    char num[32];
    std::snprintf(num, sizeof num, ".t%0*d.vmdsm", width, timestep);
    return (m.parent_path() / (stem + num)).string();
}

Result<SeriesBrickReport> brickSeries(const std::vector<SeriesStepSource>& steps,
                                      const std::string& manifestPath,
                                      const BrickerOptions& options) {
    const auto t0 = std::chrono::steady_clock::now();
    if (steps.empty()) return fail(manifestPath, ": a series needs at least one timestep");
    VMDSM_TRY(checkSameShape(steps, options.spacing.has_value()));
    const ImportSource& first = steps[0].source;
    auto layout = BrickLayout::create(first.dims, first.voxelType(), options.shape);
    if (!layout) return fail(who(first), ": ", layout.message());
    const unsigned threads =
        options.threads ? options.threads : std::max(1u, std::thread::hardware_concurrency());

    // The most steps at a time whose plans fit together; one step must fit the whole bound.
    SeriesBrickReport report;
    unsigned k = unsigned(std::min<size_t>(steps.size(), threads));
    for (;; --k) {
        const BrickerOptions so = stepOptions(options, k, threads);
        uint64_t planned = 0;
        Status bad;
        for (const SeriesStepSource& s : steps) {
            auto p = planMemory(s.source, *layout, so.threads, so.macrocell, so.memoryBytes,
                                so.programBytes);
            if (!p) {
                bad = p.error();
                break;
            }
            planned = std::max(planned, p->totalBytes());
        }
        if (bad.ok()) {
            report.concurrent = k;
            report.planBytes = planned * k;
            break;
        }
        if (k == 1) return bad.error();
    }

    std::vector<std::string> finals, parts;
    const int lastT = steps.back().timestep;
    for (const SeriesStepSource& s : steps) {
        finals.push_back(seriesStepPath(manifestPath, s.timestep, lastT));
        parts.push_back(finals.back() + ".part-" + std::to_string(::getpid()));
    }
    for (size_t i = 0; i < steps.size(); ++i)
        for (size_t j = 0; j < i; ++j)
            if (finals[i] == finals[j])
                return fail(manifestPath, ": timestep ", steps[i].timestep, " appears twice");
    std::error_code ec;
    for (size_t i = 0; i < steps.size(); ++i)
        if (fs::exists(steps[i].source.headerPath, ec) && fs::exists(finals[i], ec) &&
            fs::equivalent(steps[i].source.headerPath, finals[i], ec))
            return fail(finals[i], ": the output would overwrite the input");

    // A signal (main's handler) removes the finished steps too, and the manifest's temporary.
    std::vector<std::string> interrupted = parts;
    interrupted.push_back(manifestPath + ".tmp-" + std::to_string(::getpid()));
    registerTemporaryFileList(&interrupted);
    struct Unregister {
        ~Unregister() { registerTemporaryFileList(nullptr); }
    } unregister;

    // The steps, k at a time; progress summed over all of them.
    std::mutex mu;
    std::vector<uint64_t> done(steps.size(), 0);
    uint64_t total = 0;
    for (const SeriesStepSource& s : steps) total += s.source.dataBytes();
    std::vector<std::optional<Result<BrickReport>>> results(steps.size());
    std::atomic<size_t> next{0};
    std::atomic<bool> failed{false};
    const BrickerOptions so = stepOptions(options, report.concurrent, threads);
    const std::string manifestName = fs::path(manifestPath).filename().string();
    auto worker = [&] {
        for (;;) {
            const size_t i = next.fetch_add(1);
            if (i >= steps.size() || failed.load()) return;
            BrickerOptions o = so;
            o.provenance["series"] = {{"manifest", manifestName},
                                      {"timestep", steps[i].timestep},
                                      {"index", i},
                                      {"steps", steps.size()}};
            if (options.progress)
                o.progress = [&, i](const BrickProgress& p) {
                    std::lock_guard lk(mu);
                    done[i] = p.phase == BrickProgress::Phase::kFlushing ? p.total : p.done;
                    uint64_t sum = 0;
                    for (uint64_t d : done) sum += d;
                    options.progress(BrickProgress{
                        sum == total ? BrickProgress::Phase::kFlushing
                                     : BrickProgress::Phase::kBricking,
                        sum, total});
                };
            auto r = brickVolume(steps[i].source, parts[i], o);
            if (!r) failed.store(true);
            std::lock_guard lk(mu);
            results[i] = std::move(r);
        }
    };
    std::vector<std::thread> pool;
    for (unsigned t = 1; t < report.concurrent; ++t) pool.emplace_back(worker);
    worker();
    for (auto& t : pool) t.join();

    auto removeParts = [&] {
        for (const std::string& p : parts) fs::remove(p, ec);
    };
    for (size_t i = 0; i < steps.size(); ++i)
        if (results[i] && !*results[i]) {
            removeParts();
            return results[i]->error();
        }
    for (size_t i = 0; i < steps.size(); ++i) {
        if (!results[i]) {  // cannot happen: nothing failed, so every step ran
            removeParts();
            return fail(manifestPath, ": timestep ", steps[i].timestep, " was not bricked");
        }
    }
    std::vector<SeriesStep> listed;
    for (size_t i = 0; i < steps.size(); ++i) {
        const VolumeHeader& h = (*results[i])->header;
        SeriesStep s;
        s.timestep = steps[i].timestep;
        s.file = fs::path(finals[i]).filename().string();
        s.valueMin = h.valueMin;
        s.valueMax = h.valueMax;
        s.headerCrc = h.toJson()[VolumeHeader::kChecksumKey].get<std::string>();
        s.fileBytes = h.fileBytes;
        s.source = fs::absolute(who(steps[i].source), ec).string();
        listed.push_back(std::move(s));
    }
    for (size_t i = 0; i < steps.size(); ++i)
        if (::rename(parts[i].c_str(), finals[i].c_str()) != 0) {
            const int e = errno;
            removeParts();
            return fail(finals[i], ": cannot rename '", parts[i], "' into place: ",
                        std::strerror(e));
        }
    nlohmann::json prov = sanitizeUtf8(options.provenance);
    prov["created"] = (*results[0])->header.provenance.value("created", "");
    prov["concurrent_steps"] = report.concurrent;
    const nlohmann::json manifest =
        TimeSeries::manifestJson(listed, (*results[0])->header, prov);
    VMDSM_TRY(TimeSeries::writeManifest(manifestPath, manifest));
    for (size_t i = 0; i < steps.size(); ++i) report.steps.push_back(std::move(**results[i]));
    report.files = finals;
    report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return report;
}

}  // namespace vmdsm::volume
