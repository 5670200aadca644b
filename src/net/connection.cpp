#include "net/connection.h"

#include <poll.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <climits>
#include <cstring>
#include <thread>

#include "base/errno_text.h"
#include "net/socket.h"

namespace vmdsm::net {

using Clock = std::chrono::steady_clock;

namespace {

using base::errnoText;

// One non-blocking gather write from iov[first..k); advances the pieces past what the kernel
// took. Returns false with errno set on a socket error (EAGAIN is not an error).
bool writeSome(int fd, iovec* iov, size_t k, size_t& first) {
    while (first < k) {
        msghdr m{};
        m.msg_iov = iov + first;
        m.msg_iovlen = std::min<size_t>(k - first, IOV_MAX);
        ssize_t r = ::sendmsg(fd, &m, MSG_DONTWAIT | MSG_NOSIGNAL);
        if (r < 0) {
            if (errno == EINTR) continue;
            return errno == EAGAIN || errno == EWOULDBLOCK;
        }
        size_t left = size_t(r);
        while (left > 0 && first < k) {
            size_t t = std::min(left, iov[first].iov_len);
            iov[first].iov_base = static_cast<char*>(iov[first].iov_base) + t;
            iov[first].iov_len -= t;
            left -= t;
            if (iov[first].iov_len == 0) ++first;
        }
        if (r == 0) return true;
    }
    return true;
}

std::vector<std::byte> copyPieces(const iovec* iov, size_t first, size_t k) {
    size_t n = 0;
    for (size_t i = first; i < k; ++i) n += iov[i].iov_len;
    std::vector<std::byte> out;
    out.reserve(n);
    for (size_t i = first; i < k; ++i) {
        auto* p = static_cast<const std::byte*>(iov[i].iov_base);
        out.insert(out.end(), p, p + iov[i].iov_len);
    }
    return out;
}

}  // namespace

FrameIovecs::FrameIovecs(std::byte* header, Buffers body) {
    if (body.size() + 1 > kInline) {
        heap_.resize(body.size() + 1);
        iov_ = heap_.data();
    }
    iov_[0] = {header, kHeaderBytes};
    for (const auto& b : body)
        if (b.size) iov_[n_++] = {const_cast<void*>(b.data), b.size};
}

Connection::Connection(uint32_t i, int p, bool ch, int f, const TypeTable* table,
                       size_t stagingBytes, size_t sendQueueBytes, SendCounters* counters)
    : index(i),
      peer(p),
      channel(ch),
      fd(f),
      decoder(table, stagingBytes),
      sendQueueBytes_(sendQueueBytes),
      counters_(*counters) {}

Connection::SendResult Connection::send(MessageHeader h, Buffers body, Clock::time_point deadline,
                                        bool onLoop) {
    std::byte hdr[kHeaderBytes];
    size_t total = kHeaderBytes;
    for (const auto& b : body) total += b.size;
    h.length = uint32_t(total - kHeaderBytes);
    encodeHeader(h, hdr);
    FrameIovecs pieces(hdr, body);
    iovec* pv = pieces.data();
    const size_t k = pieces.size();

    base::MutexLock lk(mu_);
    for (;;) {
        if (closed_.load(std::memory_order_relaxed))
            return {fail("rank ", peer, ": connection closed (", closeReason_, ")")};
        if (!loopOwned_ && !directWriter_) break;  // the socket is ours
        // Somebody is writing: queue behind, within the bound.
        if (queuedBytes_ + total <= sendQueueBytes_ || queuedBytes_ == 0) {
            std::vector<std::byte> frame = copyPieces(pv, 0, k);
            queuedBytes_ += total;
            counters_.bytesQueued.fetch_add(total, std::memory_order_relaxed);
            queue_.push_back(std::move(frame));
            return {};
        }
        if (onLoop || Clock::now() >= deadline)
            return {fail("sending to rank ", peer, ": send queue full (", queuedBytes_,
                         " bytes waiting; the peer is not reading)")};
        counters_.queueWaits.fetch_add(1, std::memory_order_relaxed);
        ++spaceWaiters_;
        spaceCv_.wait_for(lk, deadline - Clock::now());
        --spaceWaiters_;
    }
    size_t first = 0;
    if (!writeSome(fd, pv, k, first)) return {fail("sending to rank ", peer, ": ", errnoText(errno))};
    if (first == k) return {};
    if (onLoop) {
        std::vector<std::byte> rest = copyPieces(pv, first, k);
        queuedBytes_ += rest.size();
        counters_.bytesQueued.fetch_add(rest.size(), std::memory_order_relaxed);
        queue_.push_back(std::move(rest));
        headSent_ = 0;
        loopOwned_ = true;
        return {Status{}, true};
    }
    // The socket is full: keep it and wait for space, outside the mutex.
    directWriter_ = true;
    counters_.sendsBlocked.fetch_add(1, std::memory_order_relaxed);
    lk.unlock();
    std::string error;
    while (first < k) {
        pollfd p{fd, POLLOUT, 0};
        int rc = ::poll(&p, 1, remainingMs(deadline));
        if (rc == 0) break;  // deadline: the rest is queued below
        if (rc < 0) {
            if (errno == EINTR) continue;
            error = "poll: " + errnoText(errno);
            break;
        }
        if (!writeSome(fd, pv, k, first)) {
            error = errnoText(errno);
            break;
        }
    }
    // Half a frame on the wire and a socket error: make sure the connection dies cleanly
    // (the loop sees it and reports the peer) rather than carrying a cut frame.
    if (!error.empty()) ::shutdown(fd, SHUT_RDWR);
    lk.lock();
    directWriter_ = false;
    const bool isClosed = closed_.load(std::memory_order_relaxed);
    if (first < k && error.empty() && !isClosed) {
        // Timed out mid-message: the rest goes first, before what others queued meanwhile.
        std::vector<std::byte> rest = copyPieces(pv, first, k);
        queuedBytes_ += rest.size();
        counters_.bytesQueued.fetch_add(rest.size(), std::memory_order_relaxed);
        queue_.push_front(std::move(rest));
        headSent_ = 0;
    }
    bool toLoop = !queue_.empty() || isClosed;
    if (!queue_.empty() && !isClosed) loopOwned_ = true;
    bool wake = spaceWaiters_ > 0;
    lk.unlock();
    if (wake) spaceCv_.notify_all();
    SendResult r;
    r.handOff = toLoop;
    if (!error.empty()) r.status = fail("sending to rank ", peer, ": ", error);
    return r;
}

std::string Connection::closeReason() const {
    base::MutexLock lk(mu_);
    return closeReason_;
}

bool Connection::queueEmpty() const {
    base::MutexLock lk(mu_);
    return queue_.empty();
}

Connection::LoopSend Connection::prepareLoopSend() {
    base::MutexLock lk(mu_);
    if (directWriter_) return LoopSend::kWriterBusy;
    if (closed_.load(std::memory_order_relaxed)) return LoopSend::kClosed;
    if (queue_.empty()) {
        loopOwned_ = false;
        return LoopSend::kEmpty;
    }
    size_t n = 0;
    for (auto it = queue_.begin(); it != queue_.end() && n < kMaxIov; ++it, ++n) {
        size_t skip = n == 0 ? headSent_ : 0;
        iov[n] = {it->data() + skip, it->size() - skip};
    }
    msg = msghdr{};
    msg.msg_iov = iov;
    msg.msg_iovlen = n;
    return LoopSend::kReady;
}

bool Connection::loopSent(size_t bytes) {
    bool more, wake;
    {
        base::MutexLock lk(mu_);
        size_t left = bytes;
        while (left > 0 && !queue_.empty()) {
            size_t rest = queue_.front().size() - headSent_;
            if (left >= rest) {
                left -= rest;
                queuedBytes_ -= queue_.front().size();
                queue_.pop_front();
                headSent_ = 0;
            } else {
                headSent_ += left;
                left = 0;
            }
        }
        more = !queue_.empty();
        if (!more) loopOwned_ = false;
        // Wake blocked senders only at the low-water mark (or when empty), not per completion:
        // each wake-up of another thread costs tens of microseconds here.
        wake = spaceWaiters_ > 0 && (!more || queuedBytes_ <= sendQueueBytes_ / 2);
    }
    if (wake) spaceCv_.notify_all();
    return more;
}

bool Connection::markClosed(const char* reason) {
    {
        base::MutexLock lk(mu_);
        if (closed_.load(std::memory_order_relaxed)) return false;
        closed_.store(true, std::memory_order_release);
        closeReason_ = reason;
        queue_.clear();
        queuedBytes_ = 0;
        loopOwned_ = false;
    }
    spaceCv_.notify_all();
    return true;
}

bool Connection::writerActive() const {
    base::MutexLock lk(mu_);
    return directWriter_;
}

void Connection::closeForStop() {
    {
        base::MutexLock lk(mu_);
        closed_.store(true, std::memory_order_release);
        if (closeReason_.empty()) closeReason_ = "stopped";
        // A thread still writing a frame (its socket is shut down, so it ends quickly) must be
        // done with the descriptor before the caller closes it.
        for (int i = 0; directWriter_ && i < 5000; ++i) {
            lk.unlock();
            ::shutdown(fd, SHUT_RDWR);
            std::this_thread::sleep_for(std::chrono::milliseconds(1));
            lk.lock();
        }
    }
    spaceCv_.notify_all();
}

}  // namespace vmdsm::net
