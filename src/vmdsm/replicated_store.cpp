#include "vmdsm/replicated_store.h"

#include <sys/mman.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <numeric>
#include <vector>

#include "base/parallel_for.h"

namespace vmdsm::dsm {

Status fillBricksParallel(const BrickSource& source, const std::vector<uint64_t>& bricks,
                          uint8_t* base, bool denseByPosition, unsigned threads) {
    if (bricks.empty()) return {};
    const uint64_t bpb = source.layout().bytesPerBrick();
    // (`base` is the destination here, hence the qualified names.)
    ::vmdsm::base::ParallelForOptions o;
    o.threads = threads;
    o.name = "fill";
    Status st = ::vmdsm::base::parallelFor(bricks.size(), o, [&](unsigned, uint64_t i) {
        return source.fillBrick(bricks[i], base + (denseByPosition ? i : bricks[i]) * bpb);
    });
    if (!st.ok()) return prefixed(st.error(), source.describe(), ": ");
    return {};
}

Result<std::unique_ptr<ReplicatedStore>> ReplicatedStore::create(const BrickSource& source,
                                                                 unsigned fillThreads) {
    std::unique_ptr<ReplicatedStore> s(new ReplicatedStore(source.layout()));
    s->bytes_ = s->layout_.totalBytes();
    VMDSM_TRY(s->mapOrFill(source, fillThreads));
    return s;
}

Status ReplicatedStore::mapOrFill(const BrickSource& source, unsigned fillThreads) {
    // A reload keeps data()'s address: render threads hold pointers into it (volume::
    // PointerAccess), so a new mapping replaces the old one in place (MAP_FIXED).
    const int fixed = data_ ? MAP_FIXED : 0;
    if (const auto ext = source.fileExtent()) {
        // MAP_SHARED, read-only: the page cache's pages themselves, one copy per machine.
        void* p = ::mmap(data_, bytes_, PROT_READ, MAP_SHARED | fixed, ext->fd, off_t(ext->offset));
        if (p != MAP_FAILED) {
            data_ = static_cast<uint8_t*>(p);
            fileMapped_ = true;
            return {};
        }
        // A file system that cannot map: fill a copy instead, as for a generator.
    }
    if (!data_ || fileMapped_) {
        void* p = ::mmap(data_, bytes_, PROT_READ | PROT_WRITE,
                         MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE | fixed, -1, 0);
        if (p == MAP_FAILED)
            return fail("replicated store: mapping ", bytes_, " bytes: ", std::strerror(errno));
        data_ = static_cast<uint8_t*>(p);
        fileMapped_ = false;
    } else if (::mprotect(data_, bytes_, PROT_READ | PROT_WRITE) != 0) {
        return fail("replicated store: mprotect: ", std::strerror(errno));
    }
    std::vector<uint64_t> all(layout_.numBricks());
    std::iota(all.begin(), all.end(), uint64_t(0));
    Status st = fillBricksParallel(source, all, data_, false, fillThreads);
    (void)::mprotect(data_, bytes_, PROT_READ);
    if (!st.ok()) return fail("replicated store: filling from ", st.message());
    return {};
}

Status ReplicatedStore::reload(const BrickSource& source, unsigned fillThreads) {
    if (source.layout().totalBytes() != bytes_ ||
        source.layout().numBricks() != layout_.numBricks())
        return fail("replicated store reload: ", source.describe(),
                    " has another layout than the volume");
    Status st = mapOrFill(source, fillThreads);
    if (!st.ok()) return fail("reload: ", st.message());
    return {};
}

void ReplicatedStore::unmap() {
    if (data_) ::munmap(data_, bytes_);
    data_ = nullptr;
    fileMapped_ = false;
}

ReplicatedStore::~ReplicatedStore() { unmap(); }

}  // namespace vmdsm::dsm
