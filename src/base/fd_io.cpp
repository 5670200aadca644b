#include "base/fd_io.h"

#include <unistd.h>

#include <algorithm>
#include <cerrno>

#include "base/errno_text.h"

namespace vmdsm::base {

namespace {

// One transfer is at most this much: Linux moves at most 0x7ffff000 bytes per call anyway, and
// ssize_t must hold the answer.
constexpr uint64_t kMaxTransfer = uint64_t(1) << 30;

// The loop shared by every form. `step(buffer offset, count, file offset)` is one system call.
// `toEnd`: stop quietly at end of file and report the count (UpTo), else end of file is an error.
template <typename Step>
Result<uint64_t> loop(uint64_t n, uint64_t offset, std::string_view name, bool writing, bool toEnd,
                      Step step) {
    uint64_t done = 0;
    while (done < n) {
        const uint64_t want = std::min(n - done, kMaxTransfer);
        const ssize_t r = step(done, want, offset + done);
        if (r < 0) {
            const int e = errno;
            if (e == EINTR) continue;
            return failErrno(e, name, writing ? ": write failed at byte " : ": read failed at byte ",
                             offset + done);
        }
        if (r == 0) {
            if (writing)
                return fail(ErrorCode::kIo, name, ": write made no progress at byte ", offset + done);
            if (toEnd) break;
            return fail(ErrorCode::kCorrupt, name, ": unexpected end of file at byte ", offset + done,
                        " (", n, " bytes wanted)");
        }
        done += uint64_t(r);
    }
    return done;
}

Status asStatus(const Result<uint64_t>& r) {
    if (r.ok()) return {};
    return r.error();
}

}  // namespace

Status preadFull(int fd, void* dst, uint64_t n, uint64_t offset, std::string_view name) {
    char* p = static_cast<char*>(dst);
    return asStatus(loop(n, offset, name, false, false, [&](uint64_t at, uint64_t c, uint64_t off) {
        return ::pread(fd, p + at, c, off_t(off));
    }));
}

Result<uint64_t> preadUpTo(int fd, void* dst, uint64_t n, uint64_t offset, std::string_view name) {
    char* p = static_cast<char*>(dst);
    return loop(n, offset, name, false, true, [&](uint64_t at, uint64_t c, uint64_t off) {
        return ::pread(fd, p + at, c, off_t(off));
    });
}

Result<uint64_t> preadSome(int fd, void* dst, uint64_t n, uint64_t offset, std::string_view name) {
    for (;;) {
        const ssize_t r = ::pread(fd, dst, std::min(n, kMaxTransfer), off_t(offset));
        if (r >= 0) return uint64_t(r);
        const int e = errno;
        if (e != EINTR) return failErrno(e, name, ": read failed at byte ", offset);
    }
}

Status pwriteFull(int fd, const void* src, uint64_t n, uint64_t offset, std::string_view name) {
    const char* p = static_cast<const char*>(src);
    return asStatus(loop(n, offset, name, true, false, [&](uint64_t at, uint64_t c, uint64_t off) {
        return ::pwrite(fd, p + at, c, off_t(off));
    }));
}

Status readFull(int fd, void* dst, uint64_t n, std::string_view name) {
    char* p = static_cast<char*>(dst);
    return asStatus(loop(n, 0, name, false, false, [&](uint64_t at, uint64_t c, uint64_t) {
        return ::read(fd, p + at, c);
    }));
}

Result<uint64_t> readUpTo(int fd, void* dst, uint64_t n, std::string_view name) {
    char* p = static_cast<char*>(dst);
    return loop(n, 0, name, false, true, [&](uint64_t at, uint64_t c, uint64_t) {
        return ::read(fd, p + at, c);
    });
}

Status writeFull(int fd, const void* src, uint64_t n, std::string_view name) {
    const char* p = static_cast<const char*>(src);
    return asStatus(loop(n, 0, name, true, false, [&](uint64_t at, uint64_t c, uint64_t) {
        return ::write(fd, p + at, c);
    }));
}

}  // namespace vmdsm::base
