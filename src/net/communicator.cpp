// The Communicator's public surface: argument checks, then the parts behind it
// (communicator_impl.h names them; the reading guide is there).
#include "net/communicator.h"

#include <chrono>
#include <string>
#include <utility>

#include "net/communicator_impl.h"

namespace vmdsm::net {

using Clock = std::chrono::steady_clock;

Communicator::Communicator(CommunicatorOptions options)
    : options_(std::move(options)), impl_(std::make_unique<Impl>(*this)) {}

Communicator::~Communicator() { stop(); }

Status Communicator::registerType(MessageType type, std::string_view name, uint32_t maxBodyBytes,
                                  Handler handler) {
    if (impl_->joined) return fail("registerType(", type, ") after join()");
    if (type < kFirstUserType || type > kMaxMessageType)
        return fail("message type ", type, " is outside ", kFirstUserType, "..", kMaxMessageType);
    if (maxBodyBytes > kMaxBodyLimit)
        return fail("message type ", type, ": bound ", maxBodyBytes, " exceeds ", kMaxBodyLimit);
    if (!impl_->table.add(type, name, maxBodyBytes))
        return fail("message type ", type, " (", name, ") is already registered or the table is full");
    impl_->handlers[type] = std::move(handler);
    return {};
}

void Communicator::onPeerLost(PeerLostCallback callback) { impl_->peerLost = std::move(callback); }

Status Communicator::join(const ClusterConfig& cluster) {
    Status s = impl_->join(cluster);
    if (!s) impl_->unjoin();  // leave the object destructible and inert
    return s;
}

bool Communicator::peerAlive(int peer) const {
    return impl_->joined && peer >= 0 && peer < size_ && impl_->alive[size_t(peer)].load();
}

void Communicator::dropPeer(int peer, std::string_view reason) {
    if (!impl_->joined || peer < 0 || peer >= size_ || peer == rank_) return;
    {
        base::MutexLock lk(impl_->dropMu);
        impl_->drops.emplace_back(peer, std::string(reason));
    }
    impl_->loop.wake();
}

Status Communicator::send(int peer, MessageType type, Buffers body) {
    return send(peer, type, body, options_.sendTimeout);
}

Status Communicator::send(int peer, MessageType type, std::span<const std::byte> body) {
    ConstBuffer b(body);
    return send(peer, type, Buffers(&b, 1), options_.sendTimeout);
}

Status Communicator::send(int peer, MessageType type, Buffers body, std::chrono::milliseconds timeout) {
    VMDSM_TRY(impl_->checkPeer(peer));
    if (type < kFirstUserType) return fail("message type ", type, " is reserved");
    size_t total = 0;
    VMDSM_TRY(impl_->checkBody(type, body, total));
    MessageHeader h;
    h.type = type;
    VMDSM_TRY(impl_->sendFrame(*impl_->conns[impl_->meshOf[size_t(peer)]], h, body,
                               Clock::now() + timeout));
    impl_->count(peer, type, 0, total + kHeaderBytes);
    return {};
}

Status Communicator::request(int peer, MessageType type, Buffers body, const RequestOptions& options,
                             ReplyCallback done) {
    if (!done) return fail("request() needs a callback");
    auto s = impl_->startRequest(peer, type, body, options, std::move(done));
    if (!s) return s.error();
    return {};
}

Result<PendingReply> Communicator::requestAsync(int peer, MessageType type, Buffers body,
                                                const RequestOptions& options) {
    auto s = impl_->startRequest(peer, type, body, options, {});
    if (!s) return s.error();
    return PendingReply(std::move(*s));
}

Result<Reply> Communicator::call(int peer, MessageType type, Buffers body, const CallOptions& options) {
    if (impl_->onLoopThread())
        return fail("call() on the event-loop thread would wait for itself; use request()");
    VMDSM_TRY(impl_->checkPeer(peer));
    if (type < kFirstUserType) return fail("message type ", type, " is reserved");
    size_t total = 0;
    VMDSM_TRY(impl_->checkBody(type, body, total));
    if (options.path != CallPath::kLoop) {
        if (auto r = impl_->channels.call(peer, type, body, options, impl_->callContext()))
            return std::move(*r);
    }
    auto s = impl_->startRequest(peer, type, body, options, {});
    if (!s) return s.error();
    return PendingReply(std::move(*s)).wait();
}

Status Communicator::reply(const Message& request, MessageType type, Buffers body) {
    return reply(request.from, type, body);
}

Status Communicator::reply(const ReplyAddress& to, MessageType type, Buffers body) {
    if (to.requestId == 0) return fail("reply to a message that was not a request");
    VMDSM_TRY(impl_->checkPeer(to.peer));
    if (to.connection >= impl_->conns.size() || impl_->conns[to.connection]->peer != to.peer)
        return fail("reply address names no connection to rank ", to.peer);
    size_t total = 0;
    VMDSM_TRY(impl_->checkBody(type, body, total));
    MessageHeader h;
    h.type = type;
    h.flags = kFlagReply;
    h.requestId = to.requestId;
    VMDSM_TRY(impl_->sendFrame(*impl_->conns[to.connection], h, body,
                               Clock::now() + options_.sendTimeout));
    impl_->count(to.peer, type, 0, total + kHeaderBytes);
    return {};
}

Status Communicator::replyError(const ReplyAddress& to, std::string_view reason) {
    if (reason.size() > wire_type::kMaxErrorReplyBytes) reason = reason.substr(0, wire_type::kMaxErrorReplyBytes);
    if (to.requestId == 0) return fail("reply to a message that was not a request");
    VMDSM_TRY(impl_->checkPeer(to.peer));
    if (to.connection >= impl_->conns.size() || impl_->conns[to.connection]->peer != to.peer)
        return fail("reply address names no connection to rank ", to.peer);
    MessageHeader h;
    h.type = wire_type::kErrorReply;
    h.flags = kFlagReply | kFlagError;
    h.requestId = to.requestId;
    ConstBuffer b(reason.data(), reason.size());
    VMDSM_TRY(impl_->sendFrame(*impl_->conns[to.connection], h, Buffers(&b, 1),
                               Clock::now() + options_.sendTimeout));
    impl_->count(to.peer, h.type, 0, reason.size() + kHeaderBytes);
    return {};
}

Status Communicator::barrier(std::chrono::milliseconds timeout) {
    Impl& I = *impl_;
    if (!I.joined) return fail("barrier() before join()");
    if (I.onLoopThread()) return fail("barrier() on the event-loop thread would wait for itself");
    uint64_t epoch;
    {
        base::MutexLock lk(I.barrierMu);
        if (I.barrierBroken) return fail("barrier: a rank is gone or the communicator stopped");
        epoch = ++I.barrierCalls;
    }
    if (I.size == 1) return {};
    auto deadline = Clock::now() + timeout;
    if (I.rank == 0) {
        I.onBarrierArrive(epoch);
    } else {
        std::byte e[8];
        for (int i = 0; i < 8; ++i) e[i] = std::byte(epoch >> (8 * i));
        ConstBuffer b(e, 8);
        VMDSM_TRY(I.checkPeer(0));
        MessageHeader h;
        h.type = wire_type::kBarrierArrive;
        VMDSM_TRY(I.sendFrame(*I.conns[I.meshOf[0]], h, Buffers(&b, 1), deadline));
        I.count(0, h.type, 0, kHeaderBytes + 8);
    }
    base::MutexLock lk(I.barrierMu);
    if (!I.barrierCv.wait_until(lk, deadline, [&]() REQUIRES(I.barrierMu) {
            return I.barrierReleased >= epoch || I.barrierBroken;
        }))
        return fail("barrier ", epoch, " timed out after ", timeout.count(), " ms");
    if (I.barrierReleased < epoch) return fail("barrier ", epoch, ": a rank is gone");
    return {};
}

NetStats Communicator::stats() const {
    const Impl& I = *impl_;
    NetStats st;
    st.rank = rank_;
    st.size = size_;
    if (!I.traffic.ready()) return st;
    for (size_t slot = 0; slot < I.traffic.slots(); ++slot) {
        MessageType type = I.table.typeOfSlot(slot);
        TypeStats ts;
        ts.type = type;
        ts.name = I.table.find(type)->name;
        RequestStats rs;
        rs.type = type;
        rs.name = ts.name;
        for (int p = 0; p < size_; ++p) {
            PeerTypeStats cell;
            cell.peer = p;
            cell.type = type;
            cell.sent = I.traffic.get(p, slot, TrafficCounters::kSent);
            cell.received = I.traffic.get(p, slot, TrafficCounters::kReceived);
            ts.sent.messages += cell.sent.messages;
            ts.sent.bytes += cell.sent.bytes;
            ts.received.messages += cell.received.messages;
            ts.received.bytes += cell.received.bytes;
            if (cell.sent.messages || cell.received.messages) st.matrix.push_back(cell);
        }
        if (ts.sent.messages || ts.received.messages) st.types.push_back(ts);
        rs.completed = I.requests.counters().succeededCount(slot);
        rs.failed = I.requests.counters().failedCount(slot);
        rs.latency = I.requests.counters().latency(slot);
        if (rs.completed || rs.failed) st.requests.push_back(std::move(rs));
    }
    for (int p = 0; p < size_; ++p) {
        if (p == rank_) continue;
        PeerStats ps;
        ps.peer = p;
        for (const auto& c : st.matrix)
            if (c.peer == p) {
                ps.sent.messages += c.sent.messages;
                ps.sent.bytes += c.sent.bytes;
                ps.received.messages += c.received.messages;
                ps.received.bytes += c.received.bytes;
            }
        ps.connected = I.alive[size_t(p)].load();
        if (!ps.connected) {
            base::MutexLock lk(I.peersMu);
            ps.closeReason = I.lostReason[size_t(p)];
        }
        st.peers.push_back(std::move(ps));
    }
    st.framesRejected = I.framesRejected.load();
    st.authFailures = I.authFailures.load();
    st.sendQueueFullWaits = I.sendCounters.queueWaits.load();
    st.bytesQueued = I.sendCounters.bytesQueued.load();
    st.sendsBlocked = I.sendCounters.sendsBlocked.load();
    return st;
}

void Communicator::stop() {
    if (impl_) impl_->stop();
}

}  // namespace vmdsm::net