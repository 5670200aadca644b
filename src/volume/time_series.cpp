#include "volume/time_series.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "volume/bricked_volume.h"

namespace vmdsm::volume {

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

constexpr uint64_t kMaxManifestBytes = uint64_t(64) << 20;

Result<std::string> readManifestText(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) return fail(path, ": cannot open: ", std::strerror(errno));
    std::ostringstream ss;
    ss << in.rdbuf();
    std::string text = ss.str();
    if (text.size() > kMaxManifestBytes) return fail(path, ": a series manifest over 64 MiB");
    if (text.size() < 9 || std::memcmp(text.data(), kSeriesMagic, 8) != 0 || text[8] != '\n')
        return fail(path, ": not a time-series manifest (no VMDSMTS1 magic line)");
    return text.substr(9);
}

template <typename T>
Status field(const json& j, const char* key, T& out, const std::string& where) {
    auto it = j.find(key);
    if (it == j.end()) return fail(where, ": field '", key, "' is missing");
    try {
        out = it->get<T>();
    } catch (const json::exception&) {
        return fail(where, ": field '", key, "' has the wrong type");
    }
    return {};
}

}  // namespace

bool TimeSeries::isSeries(const std::string& path) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return false;
    char head[8];
    ssize_t n;
    do n = ::read(fd, head, sizeof head);
    while (n < 0 && errno == EINTR);
    ::close(fd);
    return n == 8 && std::memcmp(head, kSeriesMagic, 8) == 0;
}

json TimeSeries::manifestJson(const std::vector<SeriesStep>& steps, const VolumeHeader& first,
                              const json& provenance) {
    json list = json::array();
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (const SeriesStep& s : steps) {
        list.push_back({{"timestep", s.timestep},
                        {"file", s.file},
                        {"value_range", {s.valueMin, s.valueMax}},
                        {"header_crc32", s.headerCrc},
                        {"file_bytes", s.fileBytes},
                        {"source", s.source}});
        lo = std::min(lo, s.valueMin);
        hi = std::max(hi, s.valueMax);
    }
    return json{{"format", "vmdsm-series"},
                {"version", 1},
                {"dims", {first.dims[0], first.dims[1], first.dims[2]}},
                {"voxel_type", std::string(voxelTypeName(first.voxelType))},
                {"spacing", {first.spacing[0], first.spacing[1], first.spacing[2]}},
                {"brick_levels", {first.shape.n, first.shape.m, first.shape.o}},
                {"macrocells", {first.macrocell.cellsPerMacrocell, first.macrocell.group}},
                {"value_range", {lo, hi}},
                {"steps", list},
                {"provenance", provenance}};
}

Status TimeSeries::writeManifest(const std::string& path, const json& manifest) {
    const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
    const std::string text = std::string(kSeriesMagic, 8) + "\n" + manifest.dump(1) + "\n";
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) return fail(tmp, ": cannot create: ", std::strerror(errno));
    size_t off = 0;
    while (off < text.size()) {
        const ssize_t w = ::write(fd, text.data() + off, text.size() - off);
        if (w < 0 && errno == EINTR) continue;
        if (w <= 0) {
            const int e = errno;
            ::close(fd);
            ::unlink(tmp.c_str());
            return fail(path, ": cannot write the manifest: ", std::strerror(e));
        }
        off += size_t(w);
    }
    if (::fsync(fd) != 0 || ::close(fd) != 0) {
        const int e = errno;
        ::unlink(tmp.c_str());
        return fail(path, ": flush failed: ", std::strerror(e));
    }
    if (::rename(tmp.c_str(), path.c_str()) != 0) {
        const int e = errno;
        ::unlink(tmp.c_str());
        return fail(path, ": cannot rename '", tmp, "' into place: ", std::strerror(e));
    }
    return {};
}

Result<TimeSeries> TimeSeries::open(const std::string& path) {
    auto text = readManifestText(path);
    if (!text) return text.error();
    TimeSeries ts;
    ts.path_ = path;
    try {
        ts.json_ = json::parse(*text);
    } catch (const json::exception& e) {
        return fail(path, ": the manifest is not valid JSON (", e.what(), ")");
    }
    const json& j = ts.json_;
    if (!j.is_object()) return fail(path, ": the manifest is not a JSON object");
    std::string format;
    int version = 0;
    VMDSM_TRY(field(j, "format", format, path));
    VMDSM_TRY(field(j, "version", version, path));
    if (format != "vmdsm-series" || version != 1)
        return fail(path, ": format '", format, "' version ", version,
                    " (this program reads vmdsm-series version 1)");
    std::vector<uint64_t> dims, levels, mc;
    std::string type;
    VMDSM_TRY(field(j, "dims", dims, path));
    VMDSM_TRY(field(j, "voxel_type", type, path));
    VMDSM_TRY(field(j, "brick_levels", levels, path));
    VMDSM_TRY(field(j, "macrocells", mc, path));
    if (dims.size() != 3 || levels.size() != 3 || mc.size() != 2)
        return fail(path, ": 'dims' and 'brick_levels' need 3 numbers, 'macrocells' 2");
    auto it = j.find("steps");
    if (it == j.end() || !it->is_array() || it->empty())
        return fail(path, ": the manifest lists no steps");
    ts.valueMin_ = std::numeric_limits<double>::infinity();
    ts.valueMax_ = -ts.valueMin_;
    for (size_t i = 0; i < it->size(); ++i) {
        const json& sj = (*it)[i];
        const std::string where = path + ": step " + std::to_string(i);
        if (!sj.is_object()) return fail(where, ": not an object");
        SeriesStep s;
        std::vector<double> range;
        VMDSM_TRY(field(sj, "timestep", s.timestep, where));
        VMDSM_TRY(field(sj, "file", s.file, where));
        VMDSM_TRY(field(sj, "value_range", range, where));
        VMDSM_TRY(field(sj, "header_crc32", s.headerCrc, where));
        VMDSM_TRY(field(sj, "file_bytes", s.fileBytes, where));
        if (auto src = sj.find("source"); src != sj.end() && src->is_string()) s.source = *src;
        if (range.size() != 2) return fail(where, ": 'value_range' needs 2 numbers");
        s.valueMin = range[0];
        s.valueMax = range[1];
        if (s.timestep < 0) return fail(where, ": negative timestep ", s.timestep);
        if (!ts.steps_.empty() && s.timestep <= ts.steps_.back().timestep)
            return fail(where, ": timestep ", s.timestep, " after ", ts.steps_.back().timestep,
                        " (timesteps must increase)");
        ts.steps_.push_back(std::move(s));
        ts.valueMin_ = std::min(ts.valueMin_, range[0]);
        ts.valueMax_ = std::max(ts.valueMax_, range[1]);
    }
    for (size_t i = 0; i < ts.steps_.size(); ++i) {
        const SeriesStep& s = ts.steps_[i];
        const std::string file = ts.stepPath(i);
        auto h = BrickedVolume::readHeader(file);
        if (!h)
            return fail(path, ": timestep ", s.timestep, ": ", h.message());
        const bool same = h->dims == Dims3{dims[0], dims[1], dims[2]} &&
                          voxelTypeName(h->voxelType) == type && h->shape.n == levels[0] &&
                          h->shape.m == levels[1] && h->shape.o == levels[2] &&
                          h->macrocell.cellsPerMacrocell == mc[0] && h->macrocell.group == mc[1];
        if (!same)
            return fail(path, ": timestep ", s.timestep, ": ", file,
                        " does not match the series (dims, voxel type or bricking differ)");
        const std::string crc = h->toJson()[VolumeHeader::kChecksumKey].get<std::string>();
        if (crc != s.headerCrc || h->fileBytes != s.fileBytes)
            return fail(path, ": timestep ", s.timestep, ": ", file,
                        " is not the file this series was written with (its header checksum or "
                        "size differs from the manifest's); brick the series again");
        if (i == 0) ts.first_ = std::move(*h);
    }
    return ts;
}

std::string TimeSeries::stepPath(size_t i) const {
    const fs::path f(steps_[i].file);
    if (f.is_absolute()) return f.string();
    return (fs::path(path_).parent_path() / f).string();
}

std::optional<size_t> TimeSeries::indexOf(int timestep) const {
    for (size_t i = 0; i < steps_.size(); ++i)
        if (steps_[i].timestep == timestep) return i;
    return std::nullopt;
}

size_t TimeSeries::stepAtOrBefore(int timestep) const {
    size_t best = 0;
    for (size_t i = 0; i < steps_.size(); ++i)
        if (steps_[i].timestep <= timestep) best = i;
    return best;
}

std::string TimeSeries::describeTimesteps() const {
    const size_t n = steps_.size();
    std::string out;
    bool even = n >= 3;
    for (size_t i = 2; even && i < n; ++i)
        even = steps_[i].timestep - steps_[i - 1].timestep ==
               steps_[1].timestep - steps_[0].timestep;
    if (even) {
        out = std::to_string(steps_.front().timestep) + ".." +
              std::to_string(steps_.back().timestep);
        const int step = steps_[1].timestep - steps_[0].timestep;
        if (step != 1) out += " step " + std::to_string(step);
    } else {
        for (size_t i = 0; i < n; ++i) out += (i ? ", " : "") + std::to_string(steps_[i].timestep);
    }
    return out + " (" + std::to_string(n) + (n == 1 ? " timestep)" : " timesteps)");
}

}  // namespace vmdsm::volume
