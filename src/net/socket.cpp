#include "net/socket.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <string>

#include "base/errno_text.h"

namespace vmdsm::net {

namespace {

using base::errnoText;

struct ResolvedAddress {
    sockaddr_storage addr{};
    socklen_t len = 0;
};

Result<ResolvedAddress> resolve(const HostPort& a, bool passive) {
    addrinfo hints{};
    hints.ai_family = AF_UNSPEC;
    hints.ai_socktype = SOCK_STREAM;
    hints.ai_flags = AI_NUMERICSERV | (passive ? AI_PASSIVE : 0);
    addrinfo* res = nullptr;
    std::string port = std::to_string(a.port);
    const char* host = a.host.empty() ? nullptr : a.host.c_str();
    int rc = ::getaddrinfo(host, port.c_str(), &hints, &res);
    if (rc != 0) return fail("resolving ", a.toString(), ": ", ::gai_strerror(rc));
    ResolvedAddress r;
    // Prefer IPv4 when a name has both (loopback "localhost" is the common case).
    const addrinfo* pick = res;
    for (const addrinfo* p = res; p; p = p->ai_next)
        if (p->ai_family == AF_INET) {
            pick = p;
            break;
        }
    std::memcpy(&r.addr, pick->ai_addr, pick->ai_addrlen);
    r.len = socklen_t(pick->ai_addrlen);
    ::freeaddrinfo(res);
    return r;
}

Result<HostPort> toHostPort(const sockaddr_storage& ss) {
    char buf[INET6_ADDRSTRLEN] = {};
    HostPort hp;
    if (ss.ss_family == AF_INET) {
        auto* s = reinterpret_cast<const sockaddr_in*>(&ss);
        ::inet_ntop(AF_INET, &s->sin_addr, buf, sizeof buf);
        hp.port = ntohs(s->sin_port);
    } else if (ss.ss_family == AF_INET6) {
        auto* s = reinterpret_cast<const sockaddr_in6*>(&ss);
        ::inet_ntop(AF_INET6, &s->sin6_addr, buf, sizeof buf);
        hp.port = ntohs(s->sin6_port);
    } else {
        return fail("unsupported address family ", int(ss.ss_family));
    }
    hp.host = buf;
    return hp;
}

Status waitFor(int fd, short events, Deadline deadline, const char* what) {
    for (;;) {
        pollfd p{fd, events, 0};
        int rc = ::poll(&p, 1, remainingMs(deadline));
        if (rc > 0) return {};
        if (rc == 0) return fail(what, " on descriptor ", fd, ": timed out");
        if (errno != EINTR) return fail(what, " on descriptor ", fd, ": poll: ", errnoText(errno));
    }
}

}  // namespace

Fd& Fd::operator=(Fd&& o) noexcept {
    if (this != &o) reset(o.release());
    return *this;
}

void Fd::reset(int fd) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = fd;
}

int remainingMs(Deadline deadline) {
    auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) return 0;
    if (left.count() > 1 << 30) return 1 << 30;
    return int(left.count()) + 1;  // round up so a 0.5 ms remainder still waits
}

bool isWildcardHost(const std::string& host) {
    return host.empty() || host == "0.0.0.0" || host == "::" || host == "*";
}

Result<Fd> listenOn(const HostPort& address, int backlog) {
    HostPort a = address;
    if (a.host == "*") a.host = "0.0.0.0";
    auto r = resolve(a, true);
    if (!r) return r.error();
    Fd fd(::socket(r->addr.ss_family, SOCK_STREAM | SOCK_CLOEXEC, 0));
    if (!fd) return fail("socket for listening on ", a.toString(), ": ", errnoText(errno));
    int one = 1;
    ::setsockopt(fd.get(), SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    if (::bind(fd.get(), reinterpret_cast<const sockaddr*>(&r->addr), r->len) != 0)
        return fail("binding ", a.toString(), ": ", errnoText(errno));
    if (::listen(fd.get(), backlog) != 0)
        return fail("listening on ", a.toString(), ": ", errnoText(errno));
    return fd;
}

Result<HostPort> localAddress(int fd) {
    sockaddr_storage ss{};
    socklen_t len = sizeof ss;
    if (::getsockname(fd, reinterpret_cast<sockaddr*>(&ss), &len) != 0)
        return fail("getsockname on descriptor ", fd, ": ", errnoText(errno));
    return toHostPort(ss);
}

Result<HostPort> peerAddress(int fd) {
    sockaddr_storage ss{};
    socklen_t len = sizeof ss;
    if (::getpeername(fd, reinterpret_cast<sockaddr*>(&ss), &len) != 0)
        return fail("getpeername on descriptor ", fd, ": ", errnoText(errno));
    return toHostPort(ss);
}

Result<Fd> connectTo(const HostPort& address, Deadline deadline) {
    auto r = resolve(address, false);
    if (!r) return r.error();
    Fd fd(::socket(r->addr.ss_family, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0));
    if (!fd) return fail("socket for ", address.toString(), ": ", errnoText(errno));
    int rc = ::connect(fd.get(), reinterpret_cast<const sockaddr*>(&r->addr), r->len);
    if (rc != 0 && errno != EINPROGRESS)
        return fail("connecting to ", address.toString(), ": ", errnoText(errno));
    if (rc != 0) {
        pollfd p{fd.get(), POLLOUT, 0};
        for (;;) {
            rc = ::poll(&p, 1, remainingMs(deadline));
            if (rc >= 0 || errno != EINTR) break;
        }
        if (rc == 0) return fail("connecting to ", address.toString(), ": timed out");
        if (rc < 0) return fail("connecting to ", address.toString(), ": poll: ", errnoText(errno));
        int err = 0;
        socklen_t len = sizeof err;
        ::getsockopt(fd.get(), SOL_SOCKET, SO_ERROR, &err, &len);
        if (err != 0) return fail("connecting to ", address.toString(), ": ", errnoText(err));
    }
    int flags = ::fcntl(fd.get(), F_GETFL);
    ::fcntl(fd.get(), F_SETFL, flags & ~O_NONBLOCK);
    return fd;
}

Result<Fd> acceptBefore(int listenFd, Deadline deadline) {
    for (;;) {
        if (Status s = waitFor(listenFd, POLLIN, deadline, "accepting"); !s) return s.error();
        int fd = ::accept4(listenFd, nullptr, nullptr, SOCK_CLOEXEC);
        if (fd >= 0) return Fd(fd);
        if (errno == EINTR || errno == EAGAIN || errno == ECONNABORTED) continue;
        return fail("accepting on descriptor ", listenFd, ": ", errnoText(errno));
    }
}

Status setStreamOptions(int fd, int keepAliveSeconds) {
    int one = 1;
    if (::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one) != 0)
        return fail("TCP_NODELAY on descriptor ", fd, ": ", errnoText(errno));
    if (keepAliveSeconds > 0) {
        int idle = keepAliveSeconds, intvl = std::max(1, keepAliveSeconds / 3), cnt = 3;
        unsigned userTimeoutMs = unsigned(keepAliveSeconds) * 1000u;
        ::setsockopt(fd, SOL_SOCKET, SO_KEEPALIVE, &one, sizeof one);
        ::setsockopt(fd, IPPROTO_TCP, TCP_KEEPIDLE, &idle, sizeof idle);
        ::setsockopt(fd, IPPROTO_TCP, TCP_KEEPINTVL, &intvl, sizeof intvl);
        ::setsockopt(fd, IPPROTO_TCP, TCP_KEEPCNT, &cnt, sizeof cnt);
        ::setsockopt(fd, IPPROTO_TCP, TCP_USER_TIMEOUT, &userTimeoutMs, sizeof userTimeoutMs);
    }
    return {};
}

Status readExact(int fd, void* data, size_t size, Deadline deadline) {
    auto* p = static_cast<char*>(data);
    while (size > 0) {
        ssize_t n = ::recv(fd, p, size, MSG_DONTWAIT);
        if (n > 0) {
            p += n;
            size -= size_t(n);
            continue;
        }
        if (n == 0) return fail("reading from descriptor ", fd, ": connection closed by the peer");
        if (errno == EINTR) continue;
        if (errno != EAGAIN && errno != EWOULDBLOCK)
            return fail("reading from descriptor ", fd, ": ", errnoText(errno));
        if (Status s = waitFor(fd, POLLIN, deadline, "reading"); !s) return s;
    }
    return {};
}

Status writeAll(int fd, std::span<const iovec> pieces, Deadline deadline) {
    std::vector<iovec> iov(pieces.begin(), pieces.end());
    size_t first = 0;
    while (first < iov.size()) {
        if (iov[first].iov_len == 0) {
            ++first;
            continue;
        }
        msghdr m{};
        m.msg_iov = iov.data() + first;
        m.msg_iovlen = iov.size() - first;
        ssize_t n = ::sendmsg(fd, &m, MSG_DONTWAIT | MSG_NOSIGNAL);
        if (n < 0) {
            if (errno == EINTR) continue;
            if (errno != EAGAIN && errno != EWOULDBLOCK)
                return fail("writing to descriptor ", fd, ": ", errnoText(errno));
            if (Status s = waitFor(fd, POLLOUT, deadline, "writing"); !s) return s;
            continue;
        }
        size_t left = size_t(n);
        while (left > 0 && first < iov.size()) {
            size_t k = std::min(left, iov[first].iov_len);
            iov[first].iov_base = static_cast<char*>(iov[first].iov_base) + k;
            iov[first].iov_len -= k;
            left -= k;
            if (iov[first].iov_len == 0) ++first;
        }
    }
    return {};
}

Status writeFrame(int fd, const MessageHeader& h, std::span<const std::byte> body,
                  Deadline deadline) {
    std::byte hdr[kHeaderBytes];
    MessageHeader copy = h;
    copy.length = uint32_t(body.size());
    encodeHeader(copy, hdr);
    iovec iov[2] = {{hdr, kHeaderBytes}, {const_cast<std::byte*>(body.data()), body.size()}};
    return writeAll(fd, iov, deadline);
}

Result<MessageHeader> readFrame(int fd, const TypeTable& table, std::vector<std::byte>& body,
                                Deadline deadline) {
    std::byte hdr[kHeaderBytes];
    VMDSM_TRY(readExact(fd, hdr, kHeaderBytes, deadline));
    MessageHeader h = decodeHeader(hdr);
    if (FrameError e = validateHeader(h, table); e != FrameError::kNone)
        return fail("descriptor ", fd, ": ", describe(e, h).text);
    body.resize(h.length);
    VMDSM_TRY(readExact(fd, body.data(), body.size(), deadline));
    return h;
}

}  // namespace vmdsm::net
