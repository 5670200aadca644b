#include "net/direct_channel.h"

#include <sys/socket.h>
#include <sys/time.h>

#include <cerrno>
#include <cstring>
#include <string>
#include <string_view>

#include "base/errno_text.h"
#include "net/connection.h"

namespace vmdsm::net {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

namespace {
using base::errnoText;
}  // namespace

void DirectChannel::breakOff() {
    broken_ = true;
    ::shutdown(fd_.get(), SHUT_RDWR);
}

void DirectChannel::close() {
    mu.lock();
    TimedMutexHold hold(mu, std::adopt_lock);
    broken_ = true;
    fd_.reset();
}

// recv() of exactly n bytes from a blocking socket, honouring the deadline through
// SO_RCVTIMEO (set only when it must change, so a steady stream of calls costs one recv each).
// `got` (optional) tells how many bytes arrived before a failure.
Status DirectChannel::recvExact(void* data, size_t n, Clock::time_point deadline, size_t* got) {
    auto* p = static_cast<char*>(data);
    auto* first = p;
    if (got) *got = 0;
    while (n > 0) {
        if (got) *got = size_t(p - first);
        auto left = std::chrono::duration_cast<milliseconds>(deadline - Clock::now()).count();
        if (left <= 0) return fail("timed out");
        if (rcvTimeoutMs_ < 0 || left < rcvTimeoutMs_ - 5 || left > rcvTimeoutMs_ * 2) {
            timeval tv{left / 1000, (left % 1000) * 1000};
            ::setsockopt(fd_.get(), SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
            rcvTimeoutMs_ = left;
        }
        ssize_t r = ::recv(fd_.get(), p, n, MSG_WAITALL);
        if (r > 0) {
            p += r;
            n -= size_t(r);
            continue;
        }
        if (r == 0) return fail("channel closed by the peer");
        if (errno == EINTR || errno == EAGAIN || errno == EWOULDBLOCK) continue;
        return fail(errnoText(errno));
    }
    return {};
}

Result<Reply> DirectChannel::call(MessageType type, Buffers body, const CallOptions& o,
                                  const DirectCallContext& cx) {
    const TypeInfo* info = cx.table.find(type);
    RequestCounters& counters = cx.requests.counters();
    auto start = Clock::now();
    auto deadline = start + o.timeout;
    auto failCall = [&](std::string why, bool breakChannel) -> Result<Reply> {
        if (breakChannel) breakOff();
        counters.failed(info->slot);
        return fail("request to rank ", peer, " on its direct channel: ", why);
    };
    uint64_t id = cx.requests.newId();
    std::byte hdr[kHeaderBytes];
    MessageHeader h;
    h.type = type;
    h.requestId = id;
    size_t total = 0;
    for (const auto& b : body) total += b.size;
    h.length = uint32_t(total);
    encodeHeader(h, hdr);
    FrameIovecs pieces(hdr, body);
    const std::span<const iovec> wire(pieces.data(), pieces.size());
    if (Status s = writeAll(fd_.get(), wire, deadline); !s) return failCall(s.message(), true);
    cx.traffic.count(cx.table, peer, type, TrafficCounters::kSent, kHeaderBytes + total);
    for (;;) {
        std::byte rh[kHeaderBytes];
        size_t got = 0;
        if (Status s = recvExact(rh, kHeaderBytes, deadline, &got); !s) {
            // A timeout before any byte of the reply keeps the channel usable (a late reply is
            // skipped by the next call); anything else, or a part of a header, breaks it.
            return failCall(s.message(), got > 0 || s.message() != "timed out");
        }
        MessageHeader r = decodeHeader(rh);
        if (FrameError e = validateHeader(r, cx.table); e != FrameError::kNone || !r.isReply())
            return failCall(
                e != FrameError::kNone ? describe(e, r).text : "unexpected non-reply frame", true);
        cx.traffic.count(cx.table, peer, r.type, TrafficCounters::kReceived,
                         kHeaderBytes + r.length);
        bool mine = r.requestId == id;
        if (!mine || r.isError() || !o.replyInto || r.length > o.replyCapacity) {
            std::vector<std::byte> b(r.length);
            if (Status s = recvExact(b.data(), b.size(), deadline); !s)
                return failCall(s.message(), true);
            if (!mine) continue;  // a late reply to an earlier call that timed out
            if (r.isError()) {
                counters.failed(info->slot);
                return fail("rank ", peer, " answered request ", id, " with an error: ",
                            std::string_view(reinterpret_cast<const char*>(b.data()), b.size()));
            }
            if (o.replyInto)
                return failCall("reply of " + std::to_string(r.length) +
                                    " bytes does not fit the " + std::to_string(o.replyCapacity) +
                                    "-byte buffer",
                                false);
            Reply rep;
            rep.type = r.type;
            rep.size = r.length;
            rep.body = std::move(b);
            counters.succeeded(info->slot, start);
            return rep;
        }
        if (Status s = recvExact(o.replyInto, r.length, deadline); !s)
            return failCall(s.message(), true);
        counters.succeeded(info->slot, start);
        Reply rep;
        rep.type = r.type;
        rep.size = r.length;
        return rep;
    }
}

std::optional<Result<Reply>> DirectChannels::call(int peer, MessageType type, Buffers body,
                                                  const CallOptions& o,
                                                  const DirectCallContext& cx) {
    auto& list = byPeer_[size_t(peer)];
    for (auto& ch : list) {
        if (ch->broken()) continue;
        if (!ch->mu.try_lock()) continue;
        TimedMutexHold hold(ch->mu, std::adopt_lock);
        if (ch->broken()) continue;
        return ch->call(type, body, o, cx);
    }
    if (o.path != CallPath::kDirect) return std::nullopt;
    DirectChannel* pick = nullptr;
    for (auto& ch : list)
        if (!ch->broken()) pick = ch.get();
    if (!pick) return Result<Reply>(fail("rank ", peer, " has no working direct channel"));
    if (!pick->mu.try_lock_until(Clock::now() + o.timeout))
        return Result<Reply>(
            fail("request to rank ", peer, ": timed out waiting for a direct channel"));
    TimedMutexHold hold(pick->mu, std::adopt_lock);
    if (pick->broken()) return Result<Reply>(fail("rank ", peer, "'s direct channel broke"));
    return pick->call(type, body, o, cx);
}

void DirectChannels::breakPeer(int peer) {
    for (auto& ch : byPeer_[size_t(peer)]) ch->breakOff();
}

void DirectChannels::closeAll() {
    for (auto& list : byPeer_)
        for (auto& ch : list) ch->close();
}

void DirectChannels::clear() {
    for (auto& list : byPeer_) list.clear();
}

}  // namespace vmdsm::net
