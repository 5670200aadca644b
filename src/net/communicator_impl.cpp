#include "net/communicator_impl.h"

#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <exception>

#include "net/auth.h"
#include "net/frame_decoder.h"
#include "net/mesh_join.h"
#include "net/socket.h"

namespace vmdsm::net {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

namespace {
// Set in a BarrierRelease's epoch: the barrier failed (a rank is gone).
constexpr uint64_t kBarrierFailed = uint64_t(1) << 63;
}  // namespace

Communicator::Impl::Impl(Communicator& o)
    : owner(o), opt(o.options_), log(o.options_.log), loop(log), requests(log) {}

Status Communicator::Impl::checkPeer(int peer) const {
    if (!joined) return fail("the communicator has not joined a cluster");
    if (stopped || stopRequested.load()) return fail("the communicator is stopping");
    if (peer < 0 || peer >= size) return fail("rank ", peer, " is outside 0..", size - 1);
    if (peer == rank) return fail("rank ", peer, " is this process; it cannot message itself");
    if (!alive[size_t(peer)].load(std::memory_order_acquire)) {
        base::MutexLock lk(peersMu);
        return fail("rank ", peer, " is gone: ", lostReason[size_t(peer)]);
    }
    return {};
}

Status Communicator::Impl::checkBody(MessageType type, Buffers body, size_t& total) const {
    const TypeInfo* t = table.find(type);
    if (!t) return fail("message type ", type, " is not registered");
    total = 0;
    for (const auto& b : body) total += b.size;
    if (total > t->maxBody)
        return fail("message type ", type, " (", t->name, ") body of ", total,
                    " bytes exceeds its bound of ", t->maxBody);
    return {};
}

// ---------------------------------------------------------------------------------------------
// Sink glue: each connection's decoder reports to the Impl.

namespace {
struct ConnSink final : FrameSink {
    ConnSink(Communicator::Impl& i, Connection& c) : impl(i), conn(c) {}
    BodyTarget onHeader(const MessageHeader& h) override;
    bool onMessage(const MessageHeader& h, std::span<const std::byte> body) override;
    Communicator::Impl& impl;
    Connection& conn;
};
BodyTarget ConnSink::onHeader(const MessageHeader& h) { return impl.onHeader(conn, h); }
bool ConnSink::onMessage(const MessageHeader& h, std::span<const std::byte> body) {
    return impl.onMessage(conn, h, body);
}
}  // namespace


// ---------------------------------------------------------------------------------------------
// join(): validation, the layer's own types and counters, the mesh (mesh_join.h), connections

Status Communicator::Impl::join(const ClusterConfig& cfg) {
    if (joined) return fail("join() called twice");
    if (cfg.size < 1) return fail("cluster size ", cfg.size, " is not positive");
    if (cfg.rank < 0 || cfg.rank >= cfg.size)
        return fail("rank ", cfg.rank, " is outside 0..", cfg.size - 1);
    if (cfg.size > 1 && cfg.secret.size() < kMinSecretBytes)
        return fail("a cluster of ", cfg.size, " needs a secret of at least ", kMinSecretBytes,
                    " bytes");
    if (opt.channelsPerPeer < 0 || opt.channelsPerPeer > 16)
        return fail("channelsPerPeer ", opt.channelsPerPeer, " is outside 0..16");
    if (opt.recvStagingBytes < 256) return fail("recvStagingBytes below 256");
    rank = cfg.rank;
    size = cfg.size;
    log.setRank(rank);
    owner.rank_ = rank;
    owner.size_ = size;

    // The layer's own post-handshake types.
    table.add(wire_type::kBye, "bye", 0);
    table.add(wire_type::kBarrierArrive, "barrier-arrive", 8);
    table.add(wire_type::kBarrierRelease, "barrier-release", 8);
    table.add(wire_type::kErrorReply, "error-reply", wire_type::kMaxErrorReplyBytes);
    setUpCounters();
    alive.reset(new std::atomic<bool>[size_t(size)]);
    for (int p = 0; p < size; ++p) alive[size_t(p)].store(p != rank);
    {
        base::MutexLock lk(peersMu);
        lostReason.assign(size_t(size), "");
    }
    meshOf.assign(size_t(size), kNoConnection);
    channels.resize(size);

    if (size == 1) {
        joined = true;
        return startLoop();
    }

    auto mesh = joinMesh(cfg, opt, log, authFailures);
    if (!mesh) return mesh.error();

    // Connections for the loop: mesh first (index = order), then the server ends of channels.
    auto addConn = [&](int peer, bool channel, Fd fd) {
        uint32_t idx = uint32_t(conns.size());
        conns.push_back(std::make_unique<Connection>(idx, peer, channel, fd.release(), &table,
                                                     opt.recvStagingBytes, opt.sendQueueBytes,
                                                     &sendCounters));
        return idx;
    };
    for (int p = 0; p < size; ++p) {
        if (p == rank) continue;
        Fd fd = std::move(mesh->mesh[size_t(p)]);
        if (!fd) return fail("internal: no mesh connection to rank ", p);
        meshOf[size_t(p)] = addConn(p, false, std::move(fd));
    }
    for (int p = 0; p < size; ++p)
        for (auto& fd : mesh->channelsIn[size_t(p)]) addConn(p, true, std::move(fd));
    for (int p = 0; p < size; ++p)
        for (auto& fd : mesh->channelsOut[size_t(p)]) channels.add(p, fd.release());
    joined = true;
    return startLoop();
}

void Communicator::Impl::setUpCounters() {
    traffic.setUp(size, table.slotCount());
    requests.counters().setUp(table.slotCount());
}

Status Communicator::Impl::startLoop() {
    if (Status s = loop.openWake(); !s) return s;
    unsigned entries = std::max<unsigned>(opt.ringEntries, unsigned(conns.size() * 2 + 8));
    if (Status s = loop.start(entries, opt.loopSpin, *this); !s)
        return fail("rank ", rank, ": ", s.message());
    return {};
}

// ---------------------------------------------------------------------------------------------
// Sending (connection.h decides who writes; the loop takes over a queue it hands off)

Status Communicator::Impl::sendFrame(Connection& c, MessageHeader h, Buffers body,
                                     Clock::time_point deadline) {
    Connection::SendResult r = c.send(h, body, deadline, onLoopThread());
    if (r.handOff) handOff(c);
    return std::move(r.status);
}

// ---------------------------------------------------------------------------------------------
// The loop's client: completions by connection, deadlines, the stop sequence

void Communicator::Impl::armRecv(Connection& c) {
    if (c.recvArmed || c.fdClosed || c.sawEof) return;
    auto buf = c.decoder.recvBuffer();
    if (buf.empty()) return;
    loop.prepRecv(c.index, c.fd, buf);
    c.recvArmed = true;
    ++c.inflight;
}

void Communicator::Impl::startSend(Connection& c) {
    if (c.sendArmed || c.fdClosed) return;
    switch (c.prepareLoopSend()) {
        case Connection::LoopSend::kReady:
            break;
        case Connection::LoopSend::kWriterBusy:  // it hands the queue over when its frame is out
        case Connection::LoopSend::kEmpty:
            return;
        case Connection::LoopSend::kClosed:
            maybeFinalize(c);  // a writer that found the connection closed handed it back
            return;
    }
    loop.prepSendmsg(c.index, c.fd, &c.msg);
    c.sendArmed = true;
    ++c.inflight;
}

void Communicator::Impl::onSend(Connection& c, int res) {
    c.sendArmed = false;
    --c.inflight;
    if (c.fdClosed || c.closed()) {
        maybeFinalize(c);
        return;
    }
    if (res == -EAGAIN || res == -EINTR) {
        startSend(c);
        return;
    }
    if (res < 0) {
        char why[160];
        std::snprintf(why, sizeof why, "sending failed: %s", std::strerror(-res));
        closeConnection(c, why);
        return;
    }
    if (c.loopSent(size_t(res))) startSend(c);
}

void Communicator::Impl::onRecv(Connection& c, int res) {
    c.recvArmed = false;
    --c.inflight;
    if (c.abandonedReply) {
        // A timed-out reply's body was being received into the caller's memory; that receive
        // has now finished, so the caller may get its answer and reuse the memory.
        auto s = std::move(c.abandonedReply);
        c.abandonedReply.reset();
        complete(s, fail("request ", s->id, " to rank ", s->peer, " timed out"));
    }
    if (c.fdClosed || c.closed()) {
        maybeFinalize(c);
        return;
    }
    if (res == -ECANCELED || res == -EINTR || res == -EAGAIN) {
        armRecv(c);
        return;
    }
    if (res < 0) {
        char why[160];
        std::snprintf(why, sizeof why, "receiving failed: %s", std::strerror(-res));
        closeConnection(c, why);
        return;
    }
    if (res == 0) {
        c.sawEof = true;
        if (stopping) {
            closeConnection(c, "stopped");
        } else {
            closeConnection(c, c.sawBye ? "left (said bye)" : "connection closed by the peer");
        }
        return;
    }
    ConnSink sink(*this, c);
    auto outcome = c.decoder.received(size_t(res), sink);
    if (outcome == FrameDecoder::Outcome::kError) {
        framesRejected.fetch_add(1, std::memory_order_relaxed);
        auto text = describe(c.decoder.error(), c.decoder.errorHeader());
        char why[200];
        std::snprintf(why, sizeof why, "malformed frame: %s", text.text);
        closeConnection(c, why);
        return;
    }
    if (outcome == FrameDecoder::Outcome::kStopped || c.closed()) return;
    armRecv(c);
}

void Communicator::Impl::closeConnection(Connection& c, const char* reason) {
    if (!c.markClosed(reason)) return;
    ::shutdown(c.fd, SHUT_RDWR);  // completes our in-flight receive and send
    if (!stopping) {
        if (!c.sawBye) {
            if (c.channel)
                log("closed direct channel from rank %d: %s", c.peer, reason);
            else
                log("lost rank %d: %s", c.peer, reason);
        }
    }
    if (!c.channel) peerGone(c.peer, reason);
    maybeFinalize(c);
}

void Communicator::Impl::maybeFinalize(Connection& c) {
    if (c.fdClosed || !c.closed() || c.inflight > 0) return;
    if (c.writerActive()) return;  // still using the descriptor; it hands back when done
    if (c.receivingReply) {
        // Its body was arriving into caller memory; the receive has returned, so it can end.
        auto s = std::move(c.receivingReply);
        c.receivingReply.reset();
        requests.remove(s->id);
        s->receivingOn = kNoConnection;
        complete(s, fail("request ", s->id, " to rank ", s->peer, " failed: connection ",
                         c.closeReason()));
    }
    if (c.abandonedReply) {
        auto s = std::move(c.abandonedReply);
        c.abandonedReply.reset();
        complete(s, fail("request ", s->id, " to rank ", s->peer, " timed out"));
    }
    ::close(c.fd);
    c.fdClosed = true;
}

void Communicator::Impl::peerGone(int peer, const char* reason) {
    if (!alive[size_t(peer)].exchange(false)) return;
    {
        base::MutexLock lk(peersMu);
        lostReason[size_t(peer)] = reason;
    }
    // Requests waiting on it fail now (except one whose body the loop is still receiving into
    // caller memory: that one ends when its connection is finalized).
    for (auto& s : requests.takePeer(peer))
        complete(s, fail("request to rank ", peer, " failed: rank ", peer, " ", reason));
    // Wake callers blocked on its direct channels; close its channels' server ends.
    channels.breakPeer(peer);
    for (auto& c : conns)
        if (c->channel && c->peer == peer && !c->closed()) {
            c->sawBye = true;  // reported once, for the mesh connection
            closeConnection(*c, "its rank is gone");
        }
    // Barriers: rank 0 coordinates, so only its loss breaks a barrier elsewhere; rank 0 fails
    // every barrier that can no longer complete and tells the others (a rank that left after
    // a barrier was released must not fail it for the ranks still reading the release).
    if (rank == 0 || peer == 0) {
        std::vector<uint64_t> open;
        {
            base::MutexLock lk(barrierMu);
            barrierBroken = true;
            for (const auto& [epoch, n] : barrierArrivals) open.push_back(epoch);
            barrierArrivals.clear();
            if (rank == 0 && barrierCalls > barrierReleased) open.push_back(barrierCalls);
        }
        barrierCv.notify_all();
        if (rank == 0)
            for (uint64_t e : open) releaseBarrier(e | kBarrierFailed);
    }
    if (!stopping && peerLost) {
        try {
            peerLost(peer, reason);
        } catch (const std::exception& e) {
            log("peer-lost callback threw: %s", e.what());
        } catch (...) {
            log("peer-lost callback threw");
        }
    }
}

void Communicator::Impl::expireDeadlines(Clock::time_point now) {
    for (auto& s : requests.takeExpired(now)) {
        if (s->receivingOn != kNoConnection) {
            // Its body is arriving into caller memory right now. Divert the rest, cancel the
            // receive in flight, and complete once that receive has returned (onRecv).
            Connection& c = *conns[s->receivingOn];
            c.decoder.discardCurrentBody();
            c.receivingReply.reset();
            s->receivingOn = kNoConnection;
            if (c.recvArmed) {
                c.abandonedReply = s;
                loop.prepCancelRecv(c.index);
                continue;
            }
        }
        complete(s, fail("request ", s->id, " to rank ", s->peer, " timed out after ",
                         std::chrono::duration_cast<milliseconds>(s->deadline - s->start).count(),
                         " ms"));
    }
}

bool Communicator::Impl::drained() const {
    for (const auto& c : conns) {
        if (c->closed()) continue;
        if (!c->queueEmpty()) return false;
    }
    return true;
}

void Communicator::Impl::beginStop() {
    stopping = true;
    stopDeadline = Clock::now() + opt.stopFlushTimeout;
    failAllPending("the communicator is stopping");
    for (int p = 0; p < size; ++p) {
        if (meshOf[size_t(p)] == kNoConnection) continue;
        Connection& c = *conns[meshOf[size_t(p)]];
        MessageHeader h;
        h.type = wire_type::kBye;
        (void)sendFrame(c, h, {}, Clock::now());
    }
}

void Communicator::Impl::onLoopStart() {
    for (auto& c : conns) armRecv(*c);
}

Communicator::Impl::Clock::time_point Communicator::Impl::nextWake(Clock::time_point now) {
    Clock::time_point wakeAt = now + milliseconds(500);
    if (auto d = requests.nextDeadline()) wakeAt = std::min(wakeAt, *d);
    if (stopping) wakeAt = std::min(wakeAt, now + milliseconds(5));
    return wakeAt;
}

void Communicator::Impl::onCompletion(uint32_t conn, LoopOp op, int res) {
    if (op == LoopOp::kRecv)
        onRecv(*conns[conn], res);
    else
        onSend(*conns[conn], res);
}

bool Communicator::Impl::afterBatch() {
    expireDeadlines(Clock::now());
    std::vector<std::pair<int, std::string>> dropNow;
    {
        base::MutexLock lk(dropMu);
        dropNow.swap(drops);
    }
    for (auto& [peer, why] : dropNow) {
        if (stopping || meshOf[size_t(peer)] == kNoConnection) continue;
        Connection& c = *conns[meshOf[size_t(peer)]];
        if (c.closed()) continue;
        closeConnection(c, why.c_str());  // copied by everything it reaches
    }

    if (stopRequested.load(std::memory_order_acquire) && !stopping) beginStop();
    if (stopping) {
        // Flush, then half-close, then wait for the peers' FIN (or the deadline), then close.
        bool late = Clock::now() >= stopDeadline;
        if (!flushed && (drained() || late)) {
            flushed = true;
            for (auto& c : conns)
                if (!c->closed() && !c->halfClosed) {
                    c->halfClosed = true;
                    ::shutdown(c->fd, SHUT_WR);
                }
        }
        // Mesh connections wait for the peer's FIN so our Bye is read before we close (a
        // close with unread data would reset the connection); channels need not.
        bool allEof = std::all_of(conns.begin(), conns.end(), [](const auto& c) {
            return c->closed() || c->sawEof || c->channel;
        });
        if (flushed && (allEof || late))
            for (auto& c : conns) closeConnection(*c, "stopped");
        bool idle =
            std::all_of(conns.begin(), conns.end(), [](const auto& c) { return c->fdClosed; });
        if (idle) return false;
        if (late && Clock::now() >= stopDeadline + milliseconds(1000)) {
            log("stop: %s", "gave up waiting for in-flight operations");
            return false;
        }
    }
    return true;
}

// ---------------------------------------------------------------------------------------------
// Frames arriving on a connection (loop thread)

BodyTarget Communicator::Impl::onHeader(Connection& c, const MessageHeader& h) {
    if (stopping) return {BodyTarget::kDiscard};
    if (!h.isReply() || h.isError()) return {BodyTarget::kStaged};
    std::shared_ptr<PendingReply::State> s;
    auto claim = requests.claimBody(h.requestId, c.peer, h.length, c.index, s);
    if (claim == PendingRequests::BodyClaim::kNone) return {BodyTarget::kDiscard};
    if (claim == PendingRequests::BodyClaim::kStaged) return {BodyTarget::kStaged};
    if (claim == PendingRequests::BodyClaim::kTooBig) {
        complete(s, fail("reply of ", h.length, " bytes from rank ", c.peer,
                         " does not fit the ", s->capacity, "-byte buffer of request ", s->id));
        return {BodyTarget::kDiscard};
    }
    c.receivingReply = s;
    return {BodyTarget::kExternal, s->into};
}

bool Communicator::Impl::onMessage(Connection& c, const MessageHeader& h,
                                   std::span<const std::byte> body) {
    count(c.peer, h.type, 1, kHeaderBytes + h.length);
    if (h.isReply()) {
        std::shared_ptr<PendingReply::State> s;
        if (c.receivingReply && c.receivingReply->id == h.requestId) {
            s = std::move(c.receivingReply);
            c.receivingReply.reset();
            requests.remove(h.requestId);
            s->receivingOn = kNoConnection;
            Reply r;
            r.type = h.type;
            r.size = h.length;
            complete(s, std::move(r));
            return true;
        }
        s = requests.take(h.requestId, c.peer);
        if (!s) return true;  // late reply to a request that already ended
        if (h.isError()) {
            std::string_view why(reinterpret_cast<const char*>(body.data()), body.size());
            complete(s, fail("rank ", c.peer, " answered request ", h.requestId, " with an error: ", why));
            return true;
        }
        Reply r;
        r.type = h.type;
        r.size = h.length;
        r.body.assign(body.begin(), body.end());
        complete(s, std::move(r));
        return true;
    }
    if (stopping) return true;
    switch (h.type) {
        case wire_type::kBye:
            c.sawBye = true;
            return true;
        case wire_type::kBarrierArrive:
        case wire_type::kBarrierRelease: {
            if (body.size() != 8 || (h.type == wire_type::kBarrierArrive && rank != 0)) {
                closeConnection(c, "malformed barrier message");
                return false;
            }
            uint64_t epoch = 0;
            for (int i = 0; i < 8; ++i) epoch |= uint64_t(body[size_t(i)]) << (8 * i);
            if (h.type == wire_type::kBarrierArrive) {
                onBarrierArrive(epoch);
            } else {
                {
                    base::MutexLock lk(barrierMu);
                    if (epoch & kBarrierFailed)
                        barrierBroken = true;
                    else
                        barrierReleased = std::max(barrierReleased, epoch);
                }
                barrierCv.notify_all();
            }
            return true;
        }
        default:
            break;
    }
    const Handler& handler = handlers[h.type];
    if (!handler) {
        char why[96];
        std::snprintf(why, sizeof why, "message type %u has no handler here", unsigned(h.type));
        framesRejected.fetch_add(1, std::memory_order_relaxed);
        closeConnection(c, why);
        return false;
    }
    Message m;
    m.peer = c.peer;
    m.type = h.type;
    m.requestId = h.requestId;
    m.body = body;
    m.from = ReplyAddress{c.peer, c.index, h.requestId};
    try {
        handler(m);
    } catch (const std::exception& e) {
        log("handler for message type %u threw: %s", unsigned(h.type), e.what());
    } catch (...) {
        log("handler for message type %u threw", unsigned(h.type));
    }
    return !c.closed();
}

void Communicator::Impl::onBarrierArrive(uint64_t epoch) {
    bool release = false;
    bool failed = false;
    {
        base::MutexLock lk(barrierMu);
        failed = barrierBroken;  // a rank is gone: this barrier can never complete
    }
    if (failed) {
        releaseBarrier(epoch | kBarrierFailed);
        return;
    }
    {
        base::MutexLock lk(barrierMu);
        int& n = barrierArrivals[epoch];
        if (++n == size) {
            barrierArrivals.erase(epoch);
            release = true;
        }
    }
    if (release) releaseBarrier(epoch);
}

void Communicator::Impl::releaseBarrier(uint64_t epoch) {
    if ((epoch & kBarrierFailed) == 0) {
        base::MutexLock lk(barrierMu);
        barrierReleased = std::max(barrierReleased, epoch);
    }
    barrierCv.notify_all();
    std::byte e[8];
    for (int i = 0; i < 8; ++i) e[i] = std::byte(epoch >> (8 * i));
    ConstBuffer b(e, 8);
    for (int p = 1; p < size; ++p) {
        if (!alive[size_t(p)].load()) continue;
        MessageHeader h;
        h.type = wire_type::kBarrierRelease;
        Status s = sendFrame(*conns[meshOf[size_t(p)]], h, Buffers(&b, 1),
                             Clock::now() + opt.sendTimeout);
        if (s) count(p, h.type, 0, kHeaderBytes + 8);
    }
}

// ---------------------------------------------------------------------------------------------
// Requests

void Communicator::Impl::failAllPending(const std::string& reason) {
    for (auto& s : requests.takeAllNotReceiving()) complete(s, fail("request ", s->id, " to rank ", s->peer, ": ", reason));
}

Result<std::shared_ptr<PendingReply::State>> Communicator::Impl::startRequest(
    int peer, MessageType type, Buffers body, const RequestOptions& o, ReplyCallback cb) {
    VMDSM_TRY(checkPeer(peer));
    size_t total = 0;
    VMDSM_TRY(checkBody(type, body, total));
    if (type < kFirstUserType) return fail("message type ", type, " is reserved");
    if (o.replyInto == nullptr && o.replyCapacity != 0)
        return fail("replyCapacity without replyInto");
    auto s = std::make_shared<PendingReply::State>();
    s->id = requests.newId();
    s->peer = peer;
    s->type = type;
    s->slot = table.find(type)->slot;
    s->start = Clock::now();
    s->deadline = s->start + o.timeout;
    s->into = static_cast<std::byte*>(o.replyInto);
    s->capacity = o.replyCapacity;
    s->callback = std::move(cb);
    s->spin = opt.waitSpin;
    requests.add(s);
    // A deadline earlier than the sleeping loop's next look needs a wake-up.
    loop.wakeIfBefore(s->deadline);
    MessageHeader h;
    h.type = type;
    h.requestId = s->id;
    Status sent = sendFrame(*conns[meshOf[size_t(peer)]], h, body,
                            std::min(s->deadline, Clock::now() + opt.sendTimeout));
    if (!sent) {
        if (requests.remove(s->id)) {
            // Still ours: it never went out.
            requests.counters().failed(s->slot);
            return sent.error();
        }
        // The loop already ended it (the peer vanished meanwhile); the callback has run or the
        // handle holds the error.
    } else {
        count(peer, type, 0, total + kHeaderBytes);
    }
    return s;
}

void Communicator::Impl::unjoin() {
    for (auto& c : conns) {
        ::close(c->fd);
        c->fdClosed = true;
    }
    conns.clear();
    channels.clear();
    loop.close();
    joined = false;
}

void Communicator::Impl::stop() {
    if (onLoopThread()) {
        log("stop() called from a handler on the event-loop thread; ignored");
        return;
    }
    if (stopped.load() || !joined) {
        stopped = true;
        return;
    }
    stopRequested.store(true, std::memory_order_release);
    loop.join();
    failAllPending("the communicator stopped");
    // Anything still marked as receiving has had its connection finalized or the loop gave up;
    // either way nothing writes into caller memory any more.
    {
        for (auto& s : requests.takeAll()) complete(s, fail("request ", s->id, ": the communicator stopped"));
    }
    for (auto& c : conns) {
        c->closeForStop();
        if (!c->fdClosed) {
            ::close(c->fd);
            c->fdClosed = true;
        }
    }
    channels.closeAll();
    {
        base::MutexLock lk(barrierMu);
        barrierBroken = true;
    }
    barrierCv.notify_all();
    loop.close();
    stopped = true;
}

}  // namespace vmdsm::net
