// Small socket helpers for bootstrap, handshakes, direct channels, tests and benchmarks: an
// owning descriptor, listen/connect on a HostPort, and blocking exact reads/writes with a
// deadline (poll(2) before each step, so nothing waits past the deadline). Every error names
// the address or descriptor and the errno text. Thread-safe (no shared state).
#pragma once

#include <sys/uio.h>

#include <chrono>
#include <cstddef>
#include <span>
#include <utility>
#include <vector>

#include "net/bootstrap.h"
#include "net/wire.h"
#include "base/result.h"

namespace vmdsm::net {

using Deadline = std::chrono::steady_clock::time_point;

class Fd {
public:
    Fd() = default;
    explicit Fd(int fd) : fd_(fd) {}
    Fd(Fd&& o) noexcept : fd_(std::exchange(o.fd_, -1)) {}
    Fd& operator=(Fd&& o) noexcept;
    ~Fd() { reset(); }
    Fd(const Fd&) = delete;
    Fd& operator=(const Fd&) = delete;

    int get() const { return fd_; }
    int release() { return std::exchange(fd_, -1); }
    void reset(int fd = -1);
    explicit operator bool() const { return fd_ >= 0; }

private:
    int fd_ = -1;
};

// Binds and listens (SO_REUSEADDR, CLOEXEC). Port 0 picks an ephemeral port.
Result<Fd> listenOn(const HostPort& address, int backlog = 128);
Result<HostPort> localAddress(int fd);
Result<HostPort> peerAddress(int fd);
bool isWildcardHost(const std::string& host);

// Connects with a deadline; the returned socket is blocking, CLOEXEC.
Result<Fd> connectTo(const HostPort& address, Deadline deadline);
// Accepts one connection before the deadline (CLOEXEC, blocking). An error on timeout.
Result<Fd> acceptBefore(int listenFd, Deadline deadline);

// TCP_NODELAY, SO_KEEPALIVE (idle/interval from keepAliveSeconds), TCP_USER_TIMEOUT.
Status setStreamOptions(int fd, int keepAliveSeconds);

Status readExact(int fd, void* data, size_t size, Deadline deadline);
Status writeAll(int fd, std::span<const iovec> pieces, Deadline deadline);

// One frame: header and body written with one gather write.
Status writeFrame(int fd, const MessageHeader& h, std::span<const std::byte> body,
                  Deadline deadline);
// Reads one frame validated against `table` (never reads past it). body is resized to the
// frame's length, which validateHeader bounded.
Result<MessageHeader> readFrame(int fd, const TypeTable& table, std::vector<std::byte>& body,
                                Deadline deadline);

int remainingMs(Deadline deadline);  // >= 0

}  // namespace vmdsm::net
