#include "app/dataset_input.h"

#include <fcntl.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cstring>
#include <filesystem>

#include "base/errno_text.h"
#include "volume/time_series.h"
#include "volume/volume_header.h"

namespace vmdsm::app {

namespace {

namespace fs = std::filesystem;

// The first bytes of `path` (at most 64); nullopt-like empty result with errno set on failure.
bool readHead(const std::string& path, std::string& head, int& err) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) {
        err = errno;
        return false;
    }
    char buf[64];
    ssize_t n;
    do n = ::read(fd, buf, sizeof buf);
    while (n < 0 && errno == EINTR);
    err = n < 0 ? errno : 0;
    ::close(fd);
    if (n < 0) return false;
    head.assign(buf, size_t(n));
    return true;
}

bool hasMagic(const std::string& head) {
    return head.size() >= sizeof volume::kMagic &&
           std::memcmp(head.data(), volume::kMagic, sizeof volume::kMagic) == 0;
}

}  // namespace

InputKind classifyInput(const std::string& path) {
    std::string head;
    int err = 0;
    if (!readHead(path, head, err)) {
        // A scene file that cannot be read is still a scene file: its reader names the reason.
        return fs::path(path).extension() == ".json" ? InputKind::kScene : InputKind::kMissing;
    }
    if (hasMagic(head)) return InputKind::kDataset;
    if (head.size() >= 8 && std::memcmp(head.data(), volume::kSeriesMagic, 8) == 0)
        return InputKind::kSeries;
    if (fs::path(path).extension() == ".json") return InputKind::kScene;
    for (char c : head) {
        if (std::isspace(static_cast<unsigned char>(c))) continue;
        return c == '{' ? InputKind::kScene : InputKind::kOther;
    }
    return InputKind::kOther;
}

Status checkBrickedDataset(const std::string& path) {
    std::error_code ec;
    if (fs::is_directory(path, ec))
        return fail(path, ": a directory, not a bricked dataset; run vmdsm brick first (vmdsm "
                    "brick ", path, " -o NAME.vmdsm reads a directory of TIFF slices)");
    std::string head;
    int err = 0;
    if (!readHead(path, head, err)) return fail(path, ": cannot open: ", base::errnoText(err));
    if (hasMagic(head)) return Status::Ok();
    if (head.size() >= 8 && std::memcmp(head.data(), volume::kSeriesMagic, 8) == 0)
        return fail(path, ": a time series (vmdsm info ", path, " lists its timesteps); give one "
                    "timestep's file (NAME.tNNNN.vmdsm beside it)");
    const std::string stem = fs::path(path).stem().replace_extension().string();
    return fail(path, ": not a bricked dataset (no .vmdsm magic: an unfinished or foreign file); "
                "run vmdsm brick first: vmdsm brick ",
                path, " -o ", stem.empty() ? "data" : stem, ".vmdsm (docs/bricking.md)");
}

Result<std::string> datasetFileFor(const std::string& path, int timestep) {
    if (!volume::TimeSeries::isSeries(path)) return path;
    auto ts = volume::TimeSeries::open(path);
    if (!ts) return ts.error();
    return ts->stepPath(ts->stepAtOrBefore(timestep));
}

}  // namespace vmdsm::app
