#include "base/errno_text.h"

#include <cerrno>
#include <cstring>

namespace vmdsm::base {

std::string errnoText(int e) {
    char buf[256];
    // The GNU strerror_r returns its text, which may or may not be `buf`.
    const char* s = ::strerror_r(e, buf, sizeof buf);
    if (s && *s) return s;
    return "errno " + std::to_string(e);
}

ErrorCode errnoCode(int e) {
    switch (e) {
        case ENOENT: case ENOTDIR: case ESRCH: return ErrorCode::kNotFound;
        case ETIMEDOUT: case EAGAIN: return ErrorCode::kTimeout;
        case ECONNREFUSED: case EACCES: case EPERM: case EROFS: return ErrorCode::kRefused;
        case EINTR: case ECANCELED: case ECONNRESET: case EPIPE: return ErrorCode::kCancelled;
        case ENOMEM: case ENOSYS: case EOPNOTSUPP: case ENOSPC: case EMFILE: case ENFILE:
        case EHOSTUNREACH: case ENETUNREACH:
            return ErrorCode::kUnavailable;
        case EINVAL: case EBADF: case ENAMETOOLONG: return ErrorCode::kInvalidArgument;
        default: return ErrorCode::kIo;
    }
}

}  // namespace vmdsm::base
