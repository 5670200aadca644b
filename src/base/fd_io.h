// Whole-buffer reads and writes on a file descriptor: the loops around read/write/pread/pwrite
// that retry EINTR and continue after a short transfer, so callers state what they want (these
// n bytes at this offset) and get one Status that names the file, the offset and the reason.
//
// `name` is what messages call the descriptor: a path, "socket to peer 2", "stdin".
// Messages: "<name>: read failed at byte <offset>: <errno text>" (code from errnoCode) and
// "<name>: unexpected end of file at byte <offset> (<n> bytes wanted)" (code kCorrupt).
//
// Thread safety: the pread/pwrite forms may be used by several threads on one descriptor at once
// (they do not move the file position); read/write forms need the descriptor to themselves.
// The descriptor stays owned by the caller.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>

#include "base/result.h"

namespace vmdsm::base {

// Exactly n bytes from `offset`; end of file before n bytes is an error.
Status preadFull(int fd, void* dst, uint64_t n, uint64_t offset, std::string_view name);

// Up to n bytes from `offset`, fewer only at end of file: the number read.
Result<uint64_t> preadUpTo(int fd, void* dst, uint64_t n, uint64_t offset, std::string_view name);

// One pread (EINTR retried): what the kernel gave, 0 at end of file. For streaming readers that
// take whatever is there.
Result<uint64_t> preadSome(int fd, void* dst, uint64_t n, uint64_t offset, std::string_view name);

// All n bytes at `offset`; a write that makes no progress is an error (code kIo).
Status pwriteFull(int fd, const void* src, uint64_t n, uint64_t offset, std::string_view name);

// The same at the descriptor's file position (pipes, sockets, terminals).
Status readFull(int fd, void* dst, uint64_t n, std::string_view name);
Result<uint64_t> readUpTo(int fd, void* dst, uint64_t n, std::string_view name);
Status writeFull(int fd, const void* src, uint64_t n, std::string_view name);

}  // namespace vmdsm::base
