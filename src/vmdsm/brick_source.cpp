#include "vmdsm/brick_source.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <vector>

#include "base/fd_io.h"
#include "volume/bricked_volume.h"
#include "volume/voxel_type.h"

namespace vmdsm::dsm {

Status BrickSource::fillRange(uint64_t b, uint64_t offset, void* dst, uint64_t bytes) const {
    const uint64_t size = layout().bytesPerBrick();
    if (offset > size || bytes > size - offset)
        return fail(describe(), ": range ", offset, "+", bytes, " outside brick ", b);
    if (offset == 0 && bytes == size) return fillBrick(b, dst);
    std::vector<uint8_t> tmp(size);
    VMDSM_TRY(fillBrick(b, tmp.data()));
    std::memcpy(dst, tmp.data() + offset, bytes);
    return {};
}

Result<std::unique_ptr<FileBrickSource>> FileBrickSource::open(const std::string& path) {
    auto h = volume::BrickedVolume::readHeader(path);
    if (!h) return h.error();
    auto layout = h->layout();
    if (!layout) return fail(path, ": ", layout.message());
    int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return fail(path, ": cannot open: ", std::strerror(errno));
    return std::unique_ptr<FileBrickSource>(
        new FileBrickSource(path, fd, h->dataOffset, std::move(layout.value())));
}

FileBrickSource::FileBrickSource(std::string path, int fd, uint64_t dataOffset,
                                 volume::BrickLayout layout)
    : path_(std::move(path)), fd_(fd), dataOffset_(dataOffset), layout_(std::move(layout)) {}

FileBrickSource::~FileBrickSource() {
    if (fd_ >= 0) ::close(fd_);
}

std::optional<BrickSource::FileExtent> FileBrickSource::fileExtent() const {
    // The writer puts the data on a page boundary (volume_header.h); a file that does not is
    // still read, only not mapped.
    const uint64_t page = uint64_t(::sysconf(_SC_PAGESIZE));
    if (fd_ < 0 || dataOffset_ % page != 0) return std::nullopt;
    return FileExtent{fd_, dataOffset_};
}

Status FileBrickSource::fillBrick(uint64_t b, void* dst) const {
    return fillRange(b, 0, dst, layout_.bytesPerBrick());
}

Status FileBrickSource::fillRange(uint64_t b, uint64_t offset, void* dst, uint64_t bytes) const {
    const uint64_t size = layout_.bytesPerBrick();
    if (b >= layout_.numBricks()) return fail(path_, ": brick ", b, " out of range");
    if (offset > size || bytes > size - offset)
        return fail(path_, ": range ", offset, "+", bytes, " outside brick ", b);
    return base::preadFull(fd_, dst, bytes, dataOffset_ + b * size + offset,
                           path_ + " brick " + std::to_string(b));
}

std::unique_ptr<FunctionBrickSource> makeVoxelFunctionSource(
    volume::BrickLayout layout, std::function<double(uint64_t, uint64_t, uint64_t)> value,
    std::string description) {
    auto l = std::make_shared<const volume::BrickLayout>(layout);
    auto fill = [l, value = std::move(value)](uint64_t b, void* dst) -> Status {
        if (b >= l->numBricks()) return fail("brick ", b, " out of range");
        const volume::Dims3 o = l->brickOrigin(b);
        const uint64_t e = l->brickEdge();
        volume::dispatchVoxel(l->voxelType(), [&](auto tag) {
            using T = decltype(tag);
            T* out = static_cast<T*>(dst);
            for (uint64_t x = 0; x < e; ++x)
                for (uint64_t y = 0; y < e; ++y)
                    for (uint64_t z = 0; z < e; ++z)
                        out[l->localIndex(x, y, z)] = T(value(o[0] + x, o[1] + y, o[2] + z));
        });
        return {};
    };
    return std::make_unique<FunctionBrickSource>(std::move(layout), std::move(fill),
                                                 std::move(description));
}

}  // namespace vmdsm::dsm
