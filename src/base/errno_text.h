// errnoText: the text of an errno value, and the ErrorCode it maps to, for the messages of the
// functions that call the kernel ("peer 3: connect: Connection refused").
//
// Thread safety: both functions are safe from any thread (strerror_r, not strerror).
#pragma once

#include <string>

#include "base/result.h"

namespace vmdsm::base {

// "No such file or directory" for ENOENT; "errno 1234" for a value the C library does not know.
std::string errnoText(int e);

// ENOENT -> kNotFound, ETIMEDOUT/EAGAIN -> kTimeout, ECONNREFUSED/EACCES/EPERM -> kRefused,
// EINTR/ECANCELED/ECONNRESET/EPIPE -> kCancelled, ENOMEM/ENOSPC/ENOSYS/... -> kUnavailable,
// EINVAL/EBADF -> kInvalidArgument, anything else kIo.
ErrorCode errnoCode(int e);

// fail() with errnoCode(e) and ": <errnoText(e)>" appended: failErrno(errno, "open ", path).
template <typename... Parts>
Error failErrno(int e, Parts&&... parts) {
    return fail(errnoCode(e), std::forward<Parts>(parts)..., ": ", errnoText(e));
}

}  // namespace vmdsm::base
