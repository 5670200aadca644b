#include "volume/bricked_volume.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "base/fd_io.h"

namespace vmdsm::volume {

namespace {

Result<VolumeHeader> parseHeader(int fd, const std::string& path, uint64_t fileSize) {
    if (fileSize < 16) return fail(path, ": not a vmdsm bricked volume (file has ", fileSize, " bytes)");
    char head[16];
    VMDSM_TRY(base::preadFull(fd, head, 16, 0, path + " header"));
    if (std::memcmp(head, kMagic, 8) != 0)
        return fail(path, ": not a vmdsm bricked volume (bad magic; an unfinished or foreign file)");
    uint64_t len;
    std::memcpy(&len, head + 8, 8);
    if (len == 0 || len > kHeaderReserve - 16 || 16 + len > fileSize)
        return fail(path, ": header length ", len, " is invalid");
    std::string json(len, '\0');
    VMDSM_TRY(base::preadFull(fd, json.data(), len, 16, path + " header"));
    nlohmann::json j = nlohmann::json::parse(json, nullptr, false);
    if (j.is_discarded()) return fail(path, ": header is not valid JSON");
    auto h = VolumeHeader::fromJson(j, path);
    if (!h) return h.error();
    // The bricks must not overlap the header: they start on a page after its last byte.
    if (h->dataOffset < alignUp(16 + len, kPageAlign))
        return fail(path, ": header field 'data_offset' = ", h->dataOffset,
                    " points into the header, which ends at byte ", 16 + len);
    if (h->fileBytes != fileSize)
        return fail(path, ": file has ", fileSize, " bytes but its header says ", h->fileBytes,
                    " (truncated or damaged)");
    return h;
}

}  // namespace

Result<VolumeHeader> BrickedVolume::readHeader(const std::string& path) {
    int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return fail(path, ": cannot open: ", std::strerror(errno));
    struct stat st {};
    if (::fstat(fd, &st) != 0) {
        ::close(fd);
        return fail(path, ": cannot stat: ", std::strerror(errno));
    }
    auto h = parseHeader(fd, path, uint64_t(st.st_size));
    ::close(fd);
    return h;
}

Result<BrickedVolume> BrickedVolume::open(const std::string& path) {
    int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return fail(path, ": cannot open: ", std::strerror(errno));
    struct stat st {};
    if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        ::close(fd);
        return fail(path, ": not a regular file");
    }
    auto h = parseHeader(fd, path, uint64_t(st.st_size));
    if (!h) {
        ::close(fd);
        return h.error();
    }
    auto layout = h->layout();
    if (!layout) {
        ::close(fd);
        return fail(path, ": ", layout.message());
    }
    void* map = ::mmap(nullptr, h->fileBytes, PROT_READ, MAP_SHARED, fd, 0);
    if (map == MAP_FAILED) {
        ::close(fd);
        return fail(path, ": cannot map ", h->fileBytes, " bytes: ", std::strerror(errno));
    }
    auto* bytes = static_cast<uint8_t*>(map);
    auto grid = MacrocellGrid::fromBytes(h->dims, h->macrocell, bytes + h->macrocellOffset,
                                         h->macrocellBytes, path);
    if (!grid) {
        ::munmap(map, h->fileBytes);
        ::close(fd);
        return grid.error();
    }
    return BrickedVolume(path, std::move(h.value()), std::move(layout.value()),
                         std::move(grid.value()), fd, bytes, h->fileBytes);
}

BrickedVolume::BrickedVolume(std::string path, VolumeHeader h, BrickLayout l, MacrocellGrid g,
                             int fd, uint8_t* map, uint64_t mapBytes)
    : path_(std::move(path)),
      header_(std::move(h)),
      layout_(std::move(l)),
      macrocells_(std::move(g)),
      fd_(fd),
      map_(map),
      mapBytes_(mapBytes),
      data_(map + header_.dataOffset) {}

BrickedVolume::BrickedVolume(BrickedVolume&& o) noexcept
    : path_(std::move(o.path_)),
      header_(std::move(o.header_)),
      layout_(std::move(o.layout_)),
      macrocells_(std::move(o.macrocells_)),
      fd_(o.fd_),
      map_(o.map_),
      mapBytes_(o.mapBytes_),
      data_(o.data_) {
    o.fd_ = -1;
    o.map_ = nullptr;
    o.data_ = nullptr;
}

BrickedVolume& BrickedVolume::operator=(BrickedVolume&& o) noexcept {
    if (this != &o) {
        release();
        path_ = std::move(o.path_);
        header_ = std::move(o.header_);
        layout_ = std::move(o.layout_);
        macrocells_ = std::move(o.macrocells_);
        fd_ = o.fd_;
        map_ = o.map_;
        mapBytes_ = o.mapBytes_;
        data_ = o.data_;
        o.fd_ = -1;
        o.map_ = nullptr;
        o.data_ = nullptr;
    }
    return *this;
}

BrickedVolume::~BrickedVolume() { release(); }

void BrickedVolume::release() {
    if (map_) ::munmap(map_, mapBytes_);
    if (fd_ >= 0) ::close(fd_);
    map_ = nullptr;
    fd_ = -1;
}

double BrickedVolume::voxel(uint64_t x, uint64_t y, uint64_t z) const {
    const uint64_t i = layout_.index(x, y, z);
    return dispatchVoxel(layout_.voxelType(), [&](auto tag) -> double {
        using T = decltype(tag);
        T v;
        std::memcpy(&v, data_ + i * sizeof(T), sizeof(T));
        return double(v);
    });
}

Status BrickedVolume::readBrick(uint64_t b, void* dst) const {
    if (b >= layout_.numBricks()) return fail(path_, ": brick ", b, " out of range");
    const uint64_t size = layout_.bytesPerBrick();
    return base::preadFull(fd_, dst, size, header_.dataOffset + b * size,
                           path_ + " brick " + std::to_string(b));
}

}  // namespace vmdsm::volume
