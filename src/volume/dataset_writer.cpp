#include "volume/dataset_writer.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "base/fd_io.h"

namespace vmdsm::volume {

namespace {

// Signal-safe registry of temporary paths (see header).
constexpr int kMaxTemps = 64;
char gTempPaths[kMaxTemps][4096];
std::atomic<bool> gTempUsed[kMaxTemps];

int registerTemp(const std::string& p) {
    if (p.size() >= sizeof(gTempPaths[0])) return -1;
    for (int i = 0; i < kMaxTemps; ++i) {
        bool expected = false;
        if (gTempUsed[i].compare_exchange_strong(expected, true)) {
            std::memcpy(gTempPaths[i], p.c_str(), p.size() + 1);
            return i;
        }
    }
    return -1;
}

void unregisterTemp(const std::string& p) {
    for (int i = 0; i < kMaxTemps; ++i)
        if (gTempUsed[i].load() && p == gTempPaths[i]) gTempUsed[i].store(false);
}

std::atomic<uint64_t> gCounter{0};

}  // namespace

std::atomic<const std::vector<std::string>*> gTempList{nullptr};

void removeTemporaryFilesOnSignal() {
    for (int i = 0; i < kMaxTemps; ++i)
        if (gTempUsed[i].load()) ::unlink(gTempPaths[i]);
    if (const std::vector<std::string>* l = gTempList.load())
        for (const std::string& p : *l) ::unlink(p.c_str());  // reads only; unlink is signal-safe
}

void registerTemporaryFileList(const std::vector<std::string>* paths) { gTempList.store(paths); }

DatasetWriter::DatasetWriter(std::string path, std::string tmp, int fd, BrickLayout layout,
                             DatasetInfo info)
    : path_(std::move(path)),
      tmpPath_(std::move(tmp)),
      fd_(fd),
      layout_(std::move(layout)),
      info_(std::move(info)) {}

Result<std::unique_ptr<DatasetWriter>> DatasetWriter::create(const std::string& path,
                                                             const BrickLayout& layout,
                                                             DatasetInfo info) {
    namespace fs = std::filesystem;
    std::error_code ec;
    fs::path target(path);
    fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
    if (!fs::is_directory(dir, ec))
        return fail(path, ": output directory '", dir.string(), "' does not exist");
    if (fs::is_directory(target, ec)) return fail(path, ": output path is a directory");
    std::string tmp = path + ".tmp-" + std::to_string(::getpid()) + "-" +
                      std::to_string(gCounter.fetch_add(1));
    // Registered before it exists, so that a signal arriving just after the open still removes it.
    registerTemp(tmp);
    int fd = ::open(tmp.c_str(), O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
    if (fd < 0) {
        const int e = errno;
        unregisterTemp(tmp);
        return fail(path, ": cannot create output file '", tmp, "': ", std::strerror(e));
    }
    std::unique_ptr<DatasetWriter> w(new DatasetWriter(path, tmp, fd, layout, std::move(info)));

    // Reserve the whole file now so that a full disk fails here, not hours later.
    const uint64_t macroBytes = [&] {
        uint64_t n = 0;
        for (const Dims3& d : MacrocellGrid::levelDims(layout.dims(), w->info_.macrocell))
            n += d[0] * d[1] * d[2] * sizeof(MinMax);
        return n;
    }();
    const uint64_t total =
        alignUp(kHeaderReserve + layout.totalBytes(), kPageAlign) + macroBytes;
    int rc = ::posix_fallocate(fd, 0, off_t(total));
    if (rc == EOPNOTSUPP || rc == EINVAL) {
        rc = ::ftruncate(fd, off_t(total)) == 0 ? 0 : errno;  // e.g. tmpfs without fallocate
    }
    if (rc != 0)
        return fail(path, ": cannot reserve ", total, " bytes for the output: ",
                    std::strerror(rc));
    return w;
}

DatasetWriter::~DatasetWriter() {
    if (fd_ >= 0) ::close(fd_);
    if (!committed_) {
        ::unlink(tmpPath_.c_str());
    }
    unregisterTemp(tmpPath_);
}

Status DatasetWriter::writeAll(const void* data, uint64_t size, uint64_t offset) {
    return base::pwriteFull(fd_, data, size, offset, path_);
}

Status DatasetWriter::writeBrick(uint64_t b, const void* data) {
    if (b >= layout_.numBricks())
        return fail(path_, ": brick ", b, " out of range (", layout_.numBricks(), " bricks)");
    return writeAll(data, layout_.bytesPerBrick(), kHeaderReserve + b * layout_.bytesPerBrick());
}

VolumeHeader DatasetWriter::baseHeader() const {
    VolumeHeader h;
    h.dims = layout_.dims();
    h.voxelType = layout_.voxelType();
    h.spacing = info_.spacing;
    h.shape = layout_.shape();
    h.macrocell = info_.macrocell;
    h.provenance = info_.provenance;
    h.indexToWorld = info_.indexToWorld;
    h.valueScale = info_.valueScale;
    h.dataOffset = kHeaderReserve;
    h.dataBytes = layout_.totalBytes();
    h.macrocellOffset = alignUp(h.dataOffset + h.dataBytes, kPageAlign);
    return h;
}

Result<VolumeHeader> DatasetWriter::commit(
    unsigned threads, const std::function<void(uint64_t, uint64_t)>& progress) {
    if (committed_) return fail(path_, ": already committed");
    VolumeHeader h = baseHeader();

    // Macrocells from the data as written (read back through a shared mapping of the file).
    void* map = ::mmap(nullptr, h.dataBytes, PROT_READ, MAP_SHARED, fd_, off_t(h.dataOffset));
    if (map == MAP_FAILED)
        return fail(path_, ": cannot map the written data: ", std::strerror(errno));
    ::madvise(map, h.dataBytes, MADV_SEQUENTIAL);
    MacrocellGrid grid = MacrocellGrid::build(layout_, map, h.macrocell, threads, progress);
    ::munmap(map, h.dataBytes);
    return finish(std::move(h), grid);
}

Result<VolumeHeader> DatasetWriter::commit(MacrocellGrid grid) {
    if (committed_) return fail(path_, ": already committed");
    if (grid.volumeDims() != layout_.dims() || !(grid.params() == info_.macrocell) ||
        grid.numLevels() == 0)
        return fail(path_, ": the macrocell grid given to commit does not match the volume");
    return finish(baseHeader(), grid);
}

Result<VolumeHeader> DatasetWriter::finish(VolumeHeader h, const MacrocellGrid& grid) {
    for (int l = 0; l < grid.numLevels(); ++l) h.macrocellLevels.push_back(grid.dims(l));
    h.valueMin = grid.root().min;
    h.valueMax = grid.root().max;
    // The stored form (MacrocellGrid::toBytes) level by level, without a second copy in memory.
    static_assert(sizeof(MinMax) == 8);
    h.macrocellBytes = grid.storedBytes();
    h.fileBytes = h.macrocellOffset + h.macrocellBytes;
    uint64_t off = h.macrocellOffset;
    for (int l = 0; l < grid.numLevels(); ++l) {
        const auto& mm = grid.level(l);
        VMDSM_TRY(writeAll(mm.data(), mm.size() * sizeof(MinMax), off));
        off += mm.size() * sizeof(MinMax);
    }
    if (::ftruncate(fd_, off_t(h.fileBytes)) != 0)
        return fail(path_, ": truncate failed: ", std::strerror(errno));

    // Data first, then the header that makes the file valid, then the rename.
    if (::fdatasync(fd_) != 0) return fail(path_, ": flush failed: ", std::strerror(errno));
    const std::string json = h.toJson().dump(2);
    if (16 + json.size() > kHeaderReserve)
        return fail(path_, ": header of ", json.size(), " bytes does not fit (provenance too long)");
    std::vector<char> head(kHeaderReserve, 0);
    std::memcpy(head.data(), kMagic, 8);
    const uint64_t len = json.size();
    std::memcpy(head.data() + 8, &len, 8);
    std::memcpy(head.data() + 16, json.data(), json.size());
    VMDSM_TRY(writeAll(head.data(), head.size(), 0));
    if (::fsync(fd_) != 0) return fail(path_, ": flush failed: ", std::strerror(errno));
    if (::rename(tmpPath_.c_str(), path_.c_str()) != 0)
        return fail(path_, ": cannot rename '", tmpPath_, "' into place: ", std::strerror(errno));
    committed_ = true;
    unregisterTemp(tmpPath_);
    return h;
}

}  // namespace vmdsm::volume
