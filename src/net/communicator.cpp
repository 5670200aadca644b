// The Communicator's implementation. Reading guide:
//   Impl state ............ connections, peers, channels, pending requests, counters
//   join() ................ listener, acceptor thread, rank 0's registration and peer table,
//                           mesh and channel connections, each through auth.h's handshake
//   send path ............. sendFrame(): direct sendmsg or the bounded queue
//   loop() ................ the io_uring event loop: one completion at a time, by user_data
//   FrameSink ............. ConnSink: reply pairing, handler dispatch, internal messages
//   requests .............. pending table, deadlines, completion, direct channels
//   stop() ................ Bye, flush, half-close, drain, close
#include "net/communicator.h"

#include <liburing.h>
#include <linux/futex.h>
#include <poll.h>
#include <pthread.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <climits>
#include <condition_variable>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <deque>
#include <future>
#include <map>
#include <mutex>
#include <optional>
#include <thread>
#include <unordered_map>

#include "net/auth.h"
#include "net/connection.h"
#include "net/frame_decoder.h"
#include "net/socket.h"

namespace vmdsm::net {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

namespace {

constexpr uint32_t kNoConnection = UINT32_MAX;
// Set in a BarrierRelease's epoch: the barrier failed (a rank is gone).
constexpr uint64_t kBarrierFailed = uint64_t(1) << 63;

// user_data of every submission: connection index << 8 | operation (liburing style).
enum Op : uint8_t { kOpRecv = 1, kOpSend = 2, kOpWake = 3, kOpCancel = 4 };
uint64_t userData(uint32_t conn, Op op) { return (uint64_t(conn) << 8) | uint64_t(op); }
uint32_t connOf(uint64_t ud) { return uint32_t(ud >> 8); }
Op opOf(uint64_t ud) { return Op(ud & 0xff); }

void futexWait(std::atomic<uint32_t>* w, uint32_t expected) {
    ::syscall(SYS_futex, reinterpret_cast<uint32_t*>(w), FUTEX_WAIT_PRIVATE, expected, nullptr,
              nullptr, 0);
}
void futexWakeAll(std::atomic<uint32_t>* w) {
    ::syscall(SYS_futex, reinterpret_cast<uint32_t*>(w), FUTEX_WAKE_PRIVATE, INT_MAX, nullptr,
              nullptr, 0);
}

uint64_t nsBetween(Clock::time_point a, Clock::time_point b) {
    auto d = std::chrono::duration_cast<std::chrono::nanoseconds>(b - a).count();
    return d > 0 ? uint64_t(d) : 0;
}

std::string errnoText(int e) { return std::strerror(e); }

// Default log sink: one write(2) per line, formatted in a fixed buffer.
void writeStderr(int rank, std::string_view line) {
    char buf[768];
    int n = std::snprintf(buf, sizeof buf, "vmdsm net[%d]: %.*s\n", rank, int(line.size()),
                          line.data());
    if (n > 0) {
        ssize_t ignored = ::write(2, buf, size_t(std::min(n, int(sizeof buf) - 1)));
        (void)ignored;
    }
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Request state shared by the requester and the loop.

struct PendingReply::State {
    uint64_t id = 0;
    int peer = -1;
    uint16_t slot = 0;
    MessageType type = 0;
    Clock::time_point start, deadline;
    std::byte* into = nullptr;
    size_t capacity = 0;
    ReplyCallback callback;  // if set: run on the loop thread instead of waking a waiter
    std::chrono::microseconds spin{0};
    std::atomic<uint32_t> done{0};
    std::optional<Result<Reply>> result;  // written before done = 1
    // Guarded by Impl::pendingMu_.
    std::multimap<Clock::time_point, uint64_t>::iterator deadlineIt;
    // Loop thread only: the connection whose decoder is receiving this reply's body into `into`.
    uint32_t receivingOn = kNoConnection;
};

uint64_t PendingReply::id() const { return state_ ? state_->id : 0; }

bool PendingReply::ready() const {
    return state_ && state_->done.load(std::memory_order_acquire) != 0;
}

Result<Reply> PendingReply::wait() {
    if (!state_) return fail("waiting on an empty PendingReply");
    State& s = *state_;
    if (s.spin.count() > 0) {
        auto until = Clock::now() + s.spin;
        while (s.done.load(std::memory_order_acquire) == 0 && Clock::now() < until) {
#if defined(__x86_64__)
            __builtin_ia32_pause();
#endif
        }
    }
    while (s.done.load(std::memory_order_acquire) == 0) futexWait(&s.done, 0);
    Result<Reply> r = std::move(*s.result);
    state_.reset();
    return r;
}

// ---------------------------------------------------------------------------------------------

struct ChannelClient {
    ChannelClient(int p, int f) : peer(p), fd(f) {}
    const int peer;
    Fd fd;
    std::timed_mutex mu;  // held by the calling thread for a whole call
    std::atomic<bool> broken{false};
    long rcvTimeoutMs = -1;  // SO_RCVTIMEO currently set (guarded by mu)
};

struct TrafficCell {
    std::atomic<uint64_t> messages{0};
    std::atomic<uint64_t> bytes{0};
};

struct Communicator::Impl {
    explicit Impl(Communicator& o) : owner(o), opt(o.options_) {}

    Communicator& owner;
    CommunicatorOptions& opt;

    // Registration (before join).
    TypeTable table;
    std::vector<Handler> handlers = std::vector<Handler>(size_t(kMaxMessageType) + 1);
    PeerLostCallback peerLost;
    bool joined = false;
    int rank = 0, size = 1;
    std::vector<int> joinMissing;  // after a failed join: the ranks still waited for

    // Connections: fixed after join(); indexes are stable and objects live until destruction.
    std::vector<std::unique_ptr<Connection>> conns;
    std::vector<uint32_t> meshOf;  // peer -> mesh connection index (kNoConnection for self)
    std::vector<std::vector<std::unique_ptr<ChannelClient>>> channels;  // peer -> our channels
    std::unique_ptr<std::atomic<bool>[]> alive;
    mutable std::mutex peersMu;
    std::vector<std::string> lostReason;  // guarded by peersMu

    // Loop.
    io_uring ring{};
    bool ringReady = false;
    int wakeFd = -1;
    uint64_t wakeBuf = 0;
    std::atomic<bool> wakePending{false};
    std::atomic<int64_t> loopWakeAtNs{INT64_MAX};  // when the sleeping loop will look at deadlines
    std::thread loopThread;
    std::atomic<std::thread::id> loopId{};
    std::atomic<bool> stopRequested{false};
    bool stopping = false;      // loop: Bye sent, draining
    std::atomic<bool> stopped{false};  // owner: stop() finished
    Clock::time_point stopDeadline;
    std::mutex handoffMu;
    std::vector<uint32_t> handoff;  // connections whose queue needs a loop send
    std::vector<uint32_t> toSend;   // loop-local: the same, found on the loop thread

    // Requests.
    std::atomic<uint64_t> nextId{1};
    std::mutex pendingMu;
    std::unordered_map<uint64_t, std::shared_ptr<PendingReply::State>> pending;
    std::multimap<Clock::time_point, uint64_t> deadlines;

    // Barrier.
    std::mutex barrierMu;
    std::condition_variable barrierCv;
    uint64_t barrierCalls = 0;
    uint64_t barrierReleased = 0;
    std::map<uint64_t, int> barrierArrivals;  // rank 0
    bool barrierBroken = false;

    // Counters.
    size_t slots = 0;
    std::unique_ptr<TrafficCell[]> traffic;  // [peer][slot][dir]
    std::vector<std::unique_ptr<AtomicLatencyHistogram>> latency;
    std::unique_ptr<std::atomic<uint64_t>[]> requestsDone, requestsFailed;
    std::atomic<uint64_t> framesRejected{0}, authFailures{0};
    SendCounters sendCounters;

    // ---- helpers ----
    bool onLoopThread() const { return loopId.load(std::memory_order_relaxed) == std::this_thread::get_id(); }

    void log(const char* fmt, ...) __attribute__((format(printf, 2, 3))) {
        char buf[640];
        va_list ap;
        va_start(ap, fmt);
        std::vsnprintf(buf, sizeof buf, fmt, ap);
        va_end(ap);
        if (opt.log)
            opt.log(buf);
        else
            writeStderr(rank, buf);
    }

    TrafficCell& cell(int peer, uint16_t slot, int dir) {
        return traffic[(size_t(peer) * slots + slot) * 2 + size_t(dir)];
    }
    void count(int peer, MessageType type, int dir, size_t bytes) {
        const TypeInfo* t = table.find(type);
        if (!t || peer < 0 || peer >= size) return;
        TrafficCell& c = cell(peer, t->slot, dir);
        c.messages.fetch_add(1, std::memory_order_relaxed);
        c.bytes.fetch_add(bytes, std::memory_order_relaxed);
    }

    void wakeLoop() {
        if (!wakePending.exchange(true, std::memory_order_acq_rel)) {
            uint64_t one = 1;
            ssize_t ignored = ::write(wakeFd, &one, sizeof one);
            (void)ignored;
        }
    }

    Status checkPeer(int peer) const {
        if (!joined) return fail("the communicator has not joined a cluster");
        if (stopped || stopRequested.load()) return fail("the communicator is stopping");
        if (peer < 0 || peer >= size) return fail("rank ", peer, " is outside 0..", size - 1);
        if (peer == rank) return fail("rank ", peer, " is this process; it cannot message itself");
        if (!alive[size_t(peer)].load(std::memory_order_acquire)) {
            std::lock_guard lk(peersMu);
            return fail("rank ", peer, " is gone: ", lostReason[size_t(peer)]);
        }
        return {};
    }

    Status checkBody(MessageType type, Buffers body, size_t& total) const {
        const TypeInfo* t = table.find(type);
        if (!t) return fail("message type ", type, " is not registered");
        total = 0;
        for (const auto& b : body) total += b.size;
        if (total > t->maxBody)
            return fail("message type ", type, " (", t->name, ") body of ", total,
                        " bytes exceeds its bound of ", t->maxBody);
        return {};
    }

    // ---- join ----
    Status join(const ClusterConfig& cfg);
    Status startLoop();
    void setUpCounters();

    // ---- sending ----
    Status sendFrame(Connection& c, MessageHeader h, Buffers body, Clock::time_point deadline);
    void handOff(Connection& c);

    // ---- loop ----
    void loop() noexcept;
    io_uring_sqe* sqe();
    void armRecv(Connection& c);
    void startSend(Connection& c);
    void onRecv(Connection& c, int res);
    void onSend(Connection& c, int res);
    void closeConnection(Connection& c, const char* reason);
    void maybeFinalize(Connection& c);
    void peerGone(int peer, const char* reason);
    void expireDeadlines(Clock::time_point now);
    void beginStop();
    bool drained() const;

    // ---- messages (loop thread) ----
    BodyTarget onHeader(Connection& c, const MessageHeader& h);
    bool onMessage(Connection& c, const MessageHeader& h, std::span<const std::byte> body);
    void onBarrierArrive(uint64_t epoch);
    void releaseBarrier(uint64_t epoch);

    // ---- requests ----
    Result<std::shared_ptr<PendingReply::State>> startRequest(int peer, MessageType type,
                                                              Buffers body,
                                                              const RequestOptions& o,
                                                              ReplyCallback cb);
    void complete(const std::shared_ptr<PendingReply::State>& s, Result<Reply> r);
    std::shared_ptr<PendingReply::State> takePending(uint64_t id, int peer);
    Result<Reply> callDirect(ChannelClient& ch, MessageType type, Buffers body,
                             const CallOptions& o);
    void failAllPending(const std::string& reason);

    void stop();
};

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
// join()

namespace {

struct AcceptedSet {
    std::mutex mu;
    std::condition_variable cv;
    std::vector<Fd> mesh;                                   // by peer
    std::vector<std::vector<std::pair<int, Fd>>> channels;  // by peer: (index, fd)
    std::vector<std::optional<PeerEntry>> registered;       // rank 0: by peer
    size_t accepted = 0;
    size_t expected = SIZE_MAX;  // set once the peer table is known
    size_t registrations = 0;
    bool failed = false;
    std::string error;
};

}  // namespace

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
    lostReason.assign(size_t(size), "");
    meshOf.assign(size_t(size), kNoConnection);
    channels.resize(size_t(size));

    if (size == 1) {
        joined = true;
        return startLoop();
    }

    const auto deadline = Clock::now() + opt.joinTimeout;
    auto handshakeDeadline = [&] { return std::min(deadline, Clock::now() + opt.handshakeTimeout); };
    std::span<const uint8_t> secret(cfg.secret);

    // Bootstrap frames (only during join, after the handshake).
    TypeTable boot;
    boot.add(wire_type::kRegister, "register", kMaxPeerEntryBytes);
    boot.add(wire_type::kPeerTable, "peer-table", uint32_t(4 + size_t(size) * kMaxPeerEntryBytes));

    Fd listener;
    if (cfg.listenFd >= 0) {
        listener.reset(cfg.listenFd);
    } else {
        auto l = listenOn(cfg.listen);
        if (!l) return fail("rank ", rank, ": ", l.message());
        listener = std::move(*l);
    }
    auto bound = localAddress(listener.get());
    if (!bound) return bound.error();
    PeerEntry self{cfg.listen.host, bound->port, uint8_t(opt.channelsPerPeer)};
    if (cfg.listenFd >= 0) self.host = bound->host;
    if (isWildcardHost(self.host)) {
        char name[256] = {};
        ::gethostname(name, sizeof name - 1);
        self.host = name;  // rank > 0 replaces this below with the address rank 0 sees
    }
    if (rank == 0 && !cfg.rendezvousFile.empty()) {
        HostPort pub{self.host, self.port};
        if (Status s = writeRendezvousFile(cfg.rendezvousFile, pub); !s) return s;
        log("rank 0 listening on %s (published in %s)", pub.toString().c_str(),
            cfg.rendezvousFile.c_str());
    }

    // Acceptor thread: every incoming connection, authenticated one at a time.
    AcceptedSet acc;
    acc.mesh.resize(size_t(size));
    acc.channels.resize(size_t(size));
    acc.registered.resize(size_t(size));
    std::atomic<bool> acceptorQuit{false};
    std::thread acceptor([&] {
        pthread_setname_np(pthread_self(), "vmdsm-join");
        for (;;) {
            {
                std::lock_guard lk(acc.mu);
                if (acc.accepted >= acc.expected || acc.failed) return;
            }
            if (acceptorQuit.load() || Clock::now() >= deadline) {
                std::lock_guard lk(acc.mu);
                if (!acc.failed) {
                    acc.failed = true;
                    acc.error = "timed out waiting for peers to connect";
                }
                acc.cv.notify_all();
                return;
            }
            auto fd = acceptBefore(listener.get(), std::min(deadline, Clock::now() + milliseconds(100)));
            if (!fd) continue;  // timed out this slice, or a transient accept error
            (void)setStreamOptions(fd->get(), opt.keepAliveSeconds);
            auto hello = acceptHandshake(fd->get(), secret, rank, size, handshakeDeadline());
            if (!hello) {
                authFailures.fetch_add(1);
                auto who = peerAddress(fd->get());
                log("refused a connection from %s: %s", who ? who->toString().c_str() : "?",
                    hello.message().c_str());
                continue;
            }
            int from = hello->fromRank;
            std::unique_lock lk(acc.mu);
            if (hello->purpose == ConnectionPurpose::kMesh) {
                if (from < rank || acc.mesh[size_t(from)]) {
                    log("refused a second or misdirected mesh connection from rank %d", from);
                    continue;
                }
                if (rank == 0) {
                    lk.unlock();
                    std::vector<std::byte> body;
                    auto h = readFrame(fd->get(), boot, body, handshakeDeadline());
                    std::span<const std::byte> in(body);
                    auto entry = h && h->type == wire_type::kRegister
                                     ? readPeerEntry(in)
                                     : Result<PeerEntry>(fail(h ? "expected a registration"
                                                                : h.message()));
                    if (!entry) {
                        log("rank %d did not register: %s", from, entry.message().c_str());
                        continue;
                    }
                    lk.lock();
                    acc.registered[size_t(from)] = *entry;
                    ++acc.registrations;
                }
                acc.mesh[size_t(from)] = std::move(*fd);
            } else {
                auto& list = acc.channels[size_t(from)];
                bool dup = std::any_of(list.begin(), list.end(), [&](const auto& e) {
                    return e.first == hello->channelIndex;
                });
                if (dup) {
                    log("refused a duplicate channel %d from rank %d", hello->channelIndex, from);
                    continue;
                }
                list.emplace_back(hello->channelIndex, std::move(*fd));
            }
            ++acc.accepted;
            acc.cv.notify_all();
        }
    });
    struct JoinAcceptor {
        std::thread& t;
        std::atomic<bool>& quit;
        ~JoinAcceptor() {
            quit = true;
            if (t.joinable()) t.join();
        }
    } joinAcceptor{acceptor, acceptorQuit};

    std::vector<PeerEntry> entries(static_cast<size_t>(size));
    bool haveTable = false;  // entries filled (rank 0: registrations; others: the peer table)
    // Under acc.mu: who has not connected yet, "rank 2 (at host:port)" each, and who has.
    auto describeMissing = [&]() -> std::string {
        joinMissing.clear();
        std::string missing, connected;
        for (int p = 0; p < size; ++p) {
            if (p == rank) continue;
            bool in;
            if (rank == 0 && !haveTable) {
                in = acc.registered[size_t(p)].has_value();
            } else {
                // Lower ranks we connected to ourselves; higher ranks connect to us (mesh) and
                // every peer opens its channels to us.
                in = p < rank || bool(acc.mesh[size_t(p)]);
                if (in && haveTable) in = acc.channels[size_t(p)].size() >= entries[size_t(p)].channels;
            }
            std::string addr;
            if (rank == 0 && !haveTable) {
                if (acc.registered[size_t(p)])
                    addr = HostPort{acc.registered[size_t(p)]->host, acc.registered[size_t(p)]->port}
                               .toString();
            } else if (haveTable) {
                addr = HostPort{entries[size_t(p)].host, entries[size_t(p)].port}.toString();
            }
            std::string& list = in ? connected : missing;
            list += (list.empty() ? "" : ", ") + std::string("rank ") + std::to_string(p) +
                    (addr.empty() ? "" : " at " + addr);
            if (!in) joinMissing.push_back(p);
        }
        return "; not connected: " + (missing.empty() ? std::string("none") : missing) +
               "; connected: " + (connected.empty() ? std::string("none") : connected);
    };
    auto waitAcceptor = [&](auto pred) -> Status {
        std::unique_lock lk(acc.mu);
        if (!acc.cv.wait_until(lk, deadline, [&] { return acc.failed || pred(); }))
            return fail("rank ", rank, ": timed out after ", opt.joinTimeout.count(),
                        " ms waiting for the other ranks to connect", describeMissing());
        if (acc.failed && !pred()) return fail("rank ", rank, ": ", acc.error, describeMissing());
        return {};
    };

    HostPort coordinator;
    Fd meshTo0;
    if (rank == 0) {
        if (Status s = waitAcceptor([&] { return acc.registrations == size_t(size - 1); }); !s)
            return s;
        entries[0] = self;
        for (int p = 1; p < size; ++p) entries[size_t(p)] = *acc.registered[size_t(p)];
        haveTable = true;
        std::vector<std::byte> tableBody = encodePeerTable(entries);
        size_t expected = size_t(size - 1);
        for (int p = 1; p < size; ++p) expected += entries[size_t(p)].channels;
        {
            std::lock_guard lk(acc.mu);
            acc.expected = expected;
        }
        for (int p = 1; p < size; ++p) {
            MessageHeader h;
            h.type = wire_type::kPeerTable;
            std::unique_lock lk(acc.mu);
            int fd = acc.mesh[size_t(p)].get();
            lk.unlock();
            if (Status s = writeFrame(fd, h, tableBody, deadline); !s)
                return fail("sending the peer table to rank ", p, ": ", s.message());
        }
    } else {
        // Find rank 0 and connect, retrying while it is not up yet.
        Status last = fail("no attempt");
        for (int attempt = 0;; ++attempt) {
            if (Clock::now() >= deadline)
                return fail("rank ", rank, ": could not join rank 0 within ",
                            opt.joinTimeout.count(), " ms: ", last.message());
            if (!cfg.rendezvousFile.empty() && !cfg.coordinator) {
                auto left = std::chrono::duration_cast<milliseconds>(deadline - Clock::now());
                auto hp = waitForRendezvousFile(cfg.rendezvousFile, left);
                if (!hp) return fail("rank ", rank, ": ", hp.message());
                coordinator = *hp;
            } else if (cfg.coordinator) {
                coordinator = *cfg.coordinator;
            } else {
                return fail("rank ", rank, ": no coordinator address and no rendezvous file");
            }
            auto fd = connectTo(coordinator, std::min(deadline, Clock::now() + milliseconds(1000)));
            if (fd) {
                (void)setStreamOptions(fd->get(), opt.keepAliveSeconds);
                Hello hello;
                hello.clusterSize = uint32_t(size);
                hello.fromRank = rank;
                hello.toRank = 0;
                hello.purpose = ConnectionPurpose::kMesh;
                hello.nonce = randomNonce();
                bool mismatch = false;
                last = connectHandshake(fd->get(), secret, hello, handshakeDeadline(), &mismatch);
                if (last) {
                    meshTo0 = std::move(*fd);
                    break;
                }
                // Different secrets will not agree by retrying: say so now.
                if (mismatch)
                    return fail("rank ", rank, ": rank 0 at ", coordinator.toString(), ": ",
                                last.message());
            } else {
                last = fd.error();
            }
            std::this_thread::sleep_for(milliseconds(std::min(200, 10 << std::min(attempt, 4))));
        }
        if (isWildcardHost(cfg.listen.host) && cfg.listenFd < 0) {
            if (auto local = localAddress(meshTo0.get())) self.host = local->host;
        }
        std::vector<std::byte> reg;
        appendPeerEntry(reg, self);
        MessageHeader h;
        h.type = wire_type::kRegister;
        if (Status s = writeFrame(meshTo0.get(), h, reg, deadline); !s)
            return fail("registering with rank 0: ", s.message());
        std::vector<std::byte> body;
        auto th = readFrame(meshTo0.get(), boot, body, deadline);
        if (!th) return fail("rank ", rank, ": waiting for the peer table from rank 0: ", th.message());
        if (th->type != wire_type::kPeerTable) return fail("rank 0 sent type ", th->type, ", not the peer table");
        auto peers = decodePeerTable(body, size);
        if (!peers) return peers.error();
        entries = std::move(*peers);
        size_t expected = size_t(size - 1 - rank);
        for (int p = 0; p < size; ++p)
            if (p != rank) expected += entries[size_t(p)].channels;
        std::lock_guard lk(acc.mu);
        acc.expected = expected;
        haveTable = true;
        acc.cv.notify_all();
    }

    auto addressOf = [&](int p) {
        if (p == 0 && rank != 0) return coordinator;
        return HostPort{entries[size_t(p)].host, entries[size_t(p)].port};
    };
    auto connectPeer = [&](int p, ConnectionPurpose purpose, int index) -> Result<Fd> {
        auto fd = connectTo(addressOf(p), deadline);
        if (!fd) return fail("rank ", rank, " to rank ", p, ": ", fd.message());
        (void)setStreamOptions(fd->get(), opt.keepAliveSeconds);
        Hello hello;
        hello.clusterSize = uint32_t(size);
        hello.fromRank = rank;
        hello.toRank = p;
        hello.purpose = purpose;
        hello.channelIndex = uint8_t(index);
        hello.nonce = randomNonce();
        if (Status s = connectHandshake(fd->get(), secret, hello, handshakeDeadline()); !s)
            return fail("rank ", rank, " to rank ", p, " at ", addressOf(p).toString(), ": ",
                        s.message());
        return fd;
    };

    // Our outgoing connections: mesh to every lower rank but 0 (already there), channels to all.
    std::vector<Fd> meshOut(static_cast<size_t>(size));
    if (rank > 0) meshOut[0] = std::move(meshTo0);
    for (int p = 1; p < rank; ++p) {
        auto fd = connectPeer(p, ConnectionPurpose::kMesh, 0);
        if (!fd) return fd.error();
        meshOut[size_t(p)] = std::move(*fd);
    }
    std::vector<std::vector<Fd>> channelOut(static_cast<size_t>(size));
    for (int p = 0; p < size; ++p) {
        if (p == rank) continue;
        for (int k = 0; k < opt.channelsPerPeer; ++k) {
            auto fd = connectPeer(p, ConnectionPurpose::kChannel, k);
            if (!fd) return fd.error();
            channelOut[size_t(p)].push_back(std::move(*fd));
        }
    }
    if (Status s = waitAcceptor([&] { return acc.accepted >= acc.expected; }); !s) return s;
    acceptorQuit = true;
    acceptor.join();
    listener.reset();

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
        Fd fd = p < rank ? std::move(meshOut[size_t(p)]) : std::move(acc.mesh[size_t(p)]);
        if (!fd) return fail("internal: no mesh connection to rank ", p);
        meshOf[size_t(p)] = addConn(p, false, std::move(fd));
    }
    for (int p = 0; p < size; ++p)
        for (auto& [index, fd] : acc.channels[size_t(p)]) addConn(p, true, std::move(fd));
    for (int p = 0; p < size; ++p)
        for (auto& fd : channelOut[size_t(p)])
            channels[size_t(p)].push_back(std::make_unique<ChannelClient>(p, fd.release()));
    joined = true;
    return startLoop();
}

void Communicator::Impl::setUpCounters() {
    slots = table.slotCount();
    traffic.reset(new TrafficCell[size_t(size) * slots * 2]);
    latency.clear();
    for (size_t i = 0; i < slots; ++i) latency.push_back(std::make_unique<AtomicLatencyHistogram>());
    requestsDone.reset(new std::atomic<uint64_t>[slots]);
    requestsFailed.reset(new std::atomic<uint64_t>[slots]);
    for (size_t i = 0; i < slots; ++i) {
        requestsDone[i] = 0;
        requestsFailed[i] = 0;
    }
}

Status Communicator::Impl::startLoop() {
    wakeFd = ::eventfd(0, EFD_CLOEXEC);
    if (wakeFd < 0) return fail("eventfd: ", errnoText(errno));
    std::promise<Status> ready;
    auto readyFuture = ready.get_future();
    loopThread = std::thread([this, &ready] {
        pthread_setname_np(pthread_self(), "vmdsm-net");
        loopId.store(std::this_thread::get_id());
        // The ring is created on the thread that submits to it (IORING_SETUP_SINGLE_ISSUER);
        // DEFER_TASKRUN runs completions' work only when this thread waits, so nothing
        // interrupts it mid-handler. Older kernels fall back to a plain ring.
        unsigned entries = std::max<unsigned>(opt.ringEntries, unsigned(conns.size() * 2 + 8));
        io_uring_params p{};
        p.flags = IORING_SETUP_SINGLE_ISSUER | IORING_SETUP_COOP_TASKRUN;
        if (opt.loopSpin.count() == 0) p.flags |= IORING_SETUP_DEFER_TASKRUN;
        int rc = io_uring_queue_init_params(entries, &ring, &p);
        if (rc < 0) {
            io_uring_params plain{};
            rc = io_uring_queue_init_params(entries, &ring, &plain);
        }
        if (rc < 0) {
            ready.set_value(fail("io_uring_queue_init: ", errnoText(-rc)));
            return;
        }
        ringReady = true;
        ready.set_value(Status{});
        loop();
    });
    Status s = readyFuture.get();
    if (!s) {
        loopThread.join();
        return fail("rank ", rank, ": ", s.message());
    }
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

void Communicator::Impl::handOff(Connection& c) {
    if (onLoopThread()) {
        toSend.push_back(c.index);
        return;
    }
    {
        std::lock_guard lk(handoffMu);
        handoff.push_back(c.index);
    }
    wakeLoop();
}

// ---------------------------------------------------------------------------------------------
// The event loop

io_uring_sqe* Communicator::Impl::sqe() {
    io_uring_sqe* s = io_uring_get_sqe(&ring);
    while (!s) {
        io_uring_submit(&ring);
        s = io_uring_get_sqe(&ring);
    }
    return s;
}

void Communicator::Impl::armRecv(Connection& c) {
    if (c.recvArmed || c.fdClosed || c.sawEof) return;
    auto buf = c.decoder.recvBuffer();
    if (buf.empty()) return;
    io_uring_sqe* s = sqe();
    io_uring_prep_recv(s, c.fd, buf.data(), buf.size(), 0);
    io_uring_sqe_set_data64(s, userData(c.index, kOpRecv));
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
    io_uring_sqe* s = sqe();
    io_uring_prep_sendmsg(s, c.fd, &c.msg, MSG_NOSIGNAL);
    io_uring_sqe_set_data64(s, userData(c.index, kOpSend));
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
        {
            std::lock_guard lk(pendingMu);
            auto it = pending.find(s->id);
            if (it != pending.end()) {
                deadlines.erase(it->second->deadlineIt);
                pending.erase(it);
            }
        }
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
        std::lock_guard lk(peersMu);
        lostReason[size_t(peer)] = reason;
    }
    // Requests waiting on it fail now (except one whose body the loop is still receiving into
    // caller memory: that one ends when its connection is finalized).
    std::vector<std::shared_ptr<PendingReply::State>> failed;
    {
        std::lock_guard lk(pendingMu);
        for (auto it = pending.begin(); it != pending.end();) {
            auto& s = it->second;
            if (s->peer == peer && s->receivingOn == kNoConnection) {
                deadlines.erase(s->deadlineIt);
                failed.push_back(std::move(s));
                it = pending.erase(it);
            } else {
                ++it;
            }
        }
    }
    for (auto& s : failed)
        complete(s, fail("request to rank ", peer, " failed: rank ", peer, " ", reason));
    // Wake callers blocked on its direct channels; close its channels' server ends.
    for (auto& ch : channels[size_t(peer)]) {
        ch->broken = true;
        ::shutdown(ch->fd.get(), SHUT_RDWR);
    }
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
            std::lock_guard lk(barrierMu);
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
    std::vector<std::shared_ptr<PendingReply::State>> expired;
    {
        std::lock_guard lk(pendingMu);
        while (!deadlines.empty() && deadlines.begin()->first <= now) {
            uint64_t id = deadlines.begin()->second;
            deadlines.erase(deadlines.begin());
            auto it = pending.find(id);
            if (it == pending.end()) continue;
            expired.push_back(std::move(it->second));
            pending.erase(it);
        }
    }
    for (auto& s : expired) {
        if (s->receivingOn != kNoConnection) {
            // Its body is arriving into caller memory right now. Divert the rest, cancel the
            // receive in flight, and complete once that receive has returned (onRecv).
            Connection& c = *conns[s->receivingOn];
            c.decoder.discardCurrentBody();
            c.receivingReply.reset();
            s->receivingOn = kNoConnection;
            if (c.recvArmed) {
                c.abandonedReply = s;
                io_uring_sqe* q = sqe();
                io_uring_prep_cancel64(q, userData(c.index, kOpRecv), 0);
                io_uring_sqe_set_data64(q, userData(c.index, kOpCancel));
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

void Communicator::Impl::loop() noexcept {
    {
        io_uring_sqe* s = sqe();
        io_uring_prep_read(s, wakeFd, &wakeBuf, sizeof wakeBuf, 0);
        io_uring_sqe_set_data64(s, userData(0, kOpWake));
    }
    for (auto& c : conns) armRecv(*c);
    bool flushed = false;
    for (;;) {
        // Sleep until a completion or the next deadline.
        auto now = Clock::now();
        Clock::time_point wakeAt = now + milliseconds(500);
        {
            std::lock_guard lk(pendingMu);
            if (!deadlines.empty()) wakeAt = std::min(wakeAt, deadlines.begin()->first);
        }
        if (stopping) wakeAt = std::min(wakeAt, now + milliseconds(5));
        loopWakeAtNs.store(wakeAt.time_since_epoch().count(), std::memory_order_release);
        io_uring_cqe* cqe = nullptr;
        if (opt.loopSpin.count() > 0) {
            auto until = now + opt.loopSpin;
            io_uring_submit(&ring);
            while (io_uring_peek_cqe(&ring, &cqe) != 0 && Clock::now() < until) {
            }
        }
        if (!cqe) {
            auto left = std::chrono::duration_cast<std::chrono::nanoseconds>(wakeAt - now);
            if (left.count() < 0) left = std::chrono::nanoseconds(0);
            __kernel_timespec ts{left.count() / 1000000000, left.count() % 1000000000};
            int rc = io_uring_submit_and_wait_timeout(&ring, &cqe, 1, &ts, nullptr);
            if (rc < 0 && rc != -ETIME && rc != -EINTR && rc != -EBUSY) {
                log("io_uring wait failed: %s; stopping the event loop", std::strerror(-rc));
                break;
            }
        }
        unsigned head, seen = 0;
        io_uring_for_each_cqe(&ring, head, cqe) {
            ++seen;
            uint64_t ud = io_uring_cqe_get_data64(cqe);
            int res = cqe->res;
            switch (opOf(ud)) {
                case kOpRecv:
                    onRecv(*conns[connOf(ud)], res);
                    break;
                case kOpSend:
                    onSend(*conns[connOf(ud)], res);
                    break;
                case kOpWake: {
                    wakePending.store(false, std::memory_order_release);
                    io_uring_sqe* s = sqe();
                    io_uring_prep_read(s, wakeFd, &wakeBuf, sizeof wakeBuf, 0);
                    io_uring_sqe_set_data64(s, userData(0, kOpWake));
                    break;
                }
                case kOpCancel:
                    break;
            }
        }
        io_uring_cq_advance(&ring, seen);

        // Sends handed over by other threads, then those found on this thread.
        {
            std::vector<uint32_t> list;
            {
                std::lock_guard lk(handoffMu);
                list.swap(handoff);
            }
            for (uint32_t i : list) startSend(*conns[i]);
        }
        while (!toSend.empty()) {
            std::vector<uint32_t> list;
            list.swap(toSend);
            for (uint32_t i : list) startSend(*conns[i]);
        }
        expireDeadlines(Clock::now());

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
            bool idle = std::all_of(conns.begin(), conns.end(),
                                    [](const auto& c) { return c->fdClosed; });
            if (idle) break;
            if (late && Clock::now() >= stopDeadline + milliseconds(1000)) {
                log("stop: %s", "gave up waiting for in-flight operations");
                break;
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Frames arriving on a connection (loop thread)

std::shared_ptr<PendingReply::State> Communicator::Impl::takePending(uint64_t id, int peer) {
    std::lock_guard lk(pendingMu);
    auto it = pending.find(id);
    if (it == pending.end() || it->second->peer != peer) return nullptr;
    auto s = std::move(it->second);
    deadlines.erase(s->deadlineIt);
    pending.erase(it);
    return s;
}

BodyTarget Communicator::Impl::onHeader(Connection& c, const MessageHeader& h) {
    if (stopping) return {BodyTarget::kDiscard};
    if (!h.isReply() || h.isError()) return {BodyTarget::kStaged};
    std::shared_ptr<PendingReply::State> s;
    bool tooBig = false;
    {
        std::lock_guard lk(pendingMu);
        auto it = pending.find(h.requestId);
        if (it == pending.end() || it->second->peer != c.peer) return {BodyTarget::kDiscard};
        if (!it->second->into) return {BodyTarget::kStaged};
        s = it->second;
        if (h.length > s->capacity) {
            tooBig = true;
            deadlines.erase(s->deadlineIt);
            pending.erase(it);
        } else {
            s->receivingOn = c.index;
        }
    }
    if (tooBig) {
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
            std::lock_guard lk(pendingMu);
            auto it = pending.find(h.requestId);
            if (it != pending.end()) {
                deadlines.erase(it->second->deadlineIt);
                pending.erase(it);
            }
            s->receivingOn = kNoConnection;
            Reply r;
            r.type = h.type;
            r.size = h.length;
            complete(s, std::move(r));
            return true;
        }
        s = takePending(h.requestId, c.peer);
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
                    std::lock_guard lk(barrierMu);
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
        std::lock_guard lk(barrierMu);
        failed = barrierBroken;  // a rank is gone: this barrier can never complete
    }
    if (failed) {
        releaseBarrier(epoch | kBarrierFailed);
        return;
    }
    {
        std::lock_guard lk(barrierMu);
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
        std::lock_guard lk(barrierMu);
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

void Communicator::Impl::complete(const std::shared_ptr<PendingReply::State>& s, Result<Reply> r) {
    if (r.ok()) {
        requestsDone[s->slot].fetch_add(1, std::memory_order_relaxed);
        latency[s->slot]->add(nsBetween(s->start, Clock::now()));
    } else {
        requestsFailed[s->slot].fetch_add(1, std::memory_order_relaxed);
    }
    if (s->callback) {
        ReplyCallback cb = std::move(s->callback);
        try {
            cb(std::move(r));
        } catch (const std::exception& e) {
            log("reply callback threw: %s", e.what());
        } catch (...) {
            log("reply callback threw");
        }
        s->done.store(1, std::memory_order_release);
        return;
    }
    s->result.emplace(std::move(r));
    s->done.store(1, std::memory_order_release);
    futexWakeAll(&s->done);
}

void Communicator::Impl::failAllPending(const std::string& reason) {
    std::vector<std::shared_ptr<PendingReply::State>> all;
    {
        std::lock_guard lk(pendingMu);
        for (auto it = pending.begin(); it != pending.end();) {
            if (it->second->receivingOn != kNoConnection) {
                ++it;
                continue;
            }
            deadlines.erase(it->second->deadlineIt);
            all.push_back(std::move(it->second));
            it = pending.erase(it);
        }
    }
    for (auto& s : all) complete(s, fail("request ", s->id, " to rank ", s->peer, ": ", reason));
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
    s->id = nextId.fetch_add(1, std::memory_order_relaxed);
    s->peer = peer;
    s->type = type;
    s->slot = table.find(type)->slot;
    s->start = Clock::now();
    s->deadline = s->start + o.timeout;
    s->into = static_cast<std::byte*>(o.replyInto);
    s->capacity = o.replyCapacity;
    s->callback = std::move(cb);
    s->spin = opt.waitSpin;
    {
        std::lock_guard lk(pendingMu);
        s->deadlineIt = deadlines.emplace(s->deadline, s->id);
        pending.emplace(s->id, s);
    }
    // A deadline earlier than the sleeping loop's next look needs a wake-up (rare: timeouts
    // are usually equal, so deadlines only grow).
    if (s->deadline.time_since_epoch().count() < loopWakeAtNs.load(std::memory_order_acquire))
        wakeLoop();
    MessageHeader h;
    h.type = type;
    h.requestId = s->id;
    Status sent = sendFrame(*conns[meshOf[size_t(peer)]], h, body,
                            std::min(s->deadline, Clock::now() + opt.sendTimeout));
    if (!sent) {
        std::lock_guard lk(pendingMu);
        auto it = pending.find(s->id);
        if (it != pending.end()) {
            // Still ours: it never went out.
            deadlines.erase(s->deadlineIt);
            pending.erase(it);
            requestsFailed[s->slot].fetch_add(1, std::memory_order_relaxed);
            return sent.error();
        }
        // The loop already ended it (the peer vanished meanwhile); the callback has run or the
        // handle holds the error.
    } else {
        count(peer, type, 0, total + kHeaderBytes);
    }
    return s;
}

namespace {

// recv() of exactly n bytes from a blocking socket, honouring the deadline through
// SO_RCVTIMEO (set only when it must change, so a steady stream of calls costs one recv each).
// `got` (optional) tells how many bytes arrived before a failure.
Status recvExact(ChannelClient& ch, void* data, size_t n, Clock::time_point deadline,
                 size_t* got = nullptr) {
    auto* p = static_cast<char*>(data);
    auto* first = p;
    if (got) *got = 0;
    while (n > 0) {
        if (got) *got = size_t(p - first);
        auto left = std::chrono::duration_cast<milliseconds>(deadline - Clock::now()).count();
        if (left <= 0) return fail("timed out");
        if (ch.rcvTimeoutMs < 0 || left < ch.rcvTimeoutMs - 5 || left > ch.rcvTimeoutMs * 2) {
            timeval tv{left / 1000, (left % 1000) * 1000};
            ::setsockopt(ch.fd.get(), SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
            ch.rcvTimeoutMs = left;
        }
        ssize_t r = ::recv(ch.fd.get(), p, n, MSG_WAITALL);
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

}  // namespace

Result<Reply> Communicator::Impl::callDirect(ChannelClient& ch, MessageType type, Buffers body,
                                             const CallOptions& o) {
    const int peer = ch.peer;
    const TypeInfo* info = table.find(type);
    auto start = Clock::now();
    auto deadline = start + o.timeout;
    auto failCall = [&](std::string why, bool breakChannel) -> Result<Reply> {
        if (breakChannel) {
            ch.broken = true;
            ::shutdown(ch.fd.get(), SHUT_RDWR);
        }
        requestsFailed[info->slot].fetch_add(1, std::memory_order_relaxed);
        return fail("request to rank ", peer, " on its direct channel: ", why);
    };
    uint64_t id = nextId.fetch_add(1, std::memory_order_relaxed);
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
    if (Status s = writeAll(ch.fd.get(), wire, deadline); !s)
        return failCall(s.message(), true);
    count(peer, type, 0, kHeaderBytes + total);
    for (;;) {
        std::byte rh[kHeaderBytes];
        size_t got = 0;
        if (Status s = recvExact(ch, rh, kHeaderBytes, deadline, &got); !s) {
            // A timeout before any byte of the reply keeps the channel usable (a late reply is
            // skipped by the next call); anything else, or a part of a header, breaks it.
            return failCall(s.message(), got > 0 || s.message() != "timed out");
        }
        MessageHeader r = decodeHeader(rh);
        if (FrameError e = validateHeader(r, table); e != FrameError::kNone || !r.isReply())
            return failCall(e != FrameError::kNone ? describe(e, r).text : "unexpected non-reply frame",
                            true);
        count(peer, r.type, 1, kHeaderBytes + r.length);
        bool mine = r.requestId == id;
        if (!mine || r.isError() || !o.replyInto || r.length > o.replyCapacity) {
            std::vector<std::byte> b(r.length);
            if (Status s = recvExact(ch, b.data(), b.size(), deadline); !s)
                return failCall(s.message(), true);
            if (!mine) continue;  // a late reply to an earlier call that timed out
            if (r.isError()) {
                requestsFailed[info->slot].fetch_add(1, std::memory_order_relaxed);
                return fail("rank ", peer, " answered request ", id, " with an error: ",
                            std::string_view(reinterpret_cast<const char*>(b.data()), b.size()));
            }
            if (o.replyInto)
                return failCall("reply of " + std::to_string(r.length) + " bytes does not fit the " +
                                    std::to_string(o.replyCapacity) + "-byte buffer",
                                false);
            Reply rep;
            rep.type = r.type;
            rep.size = r.length;
            rep.body = std::move(b);
            requestsDone[info->slot].fetch_add(1, std::memory_order_relaxed);
            latency[info->slot]->add(nsBetween(start, Clock::now()));
            return rep;
        }
        if (Status s = recvExact(ch, o.replyInto, r.length, deadline); !s)
            return failCall(s.message(), true);
        requestsDone[info->slot].fetch_add(1, std::memory_order_relaxed);
        latency[info->slot]->add(nsBetween(start, Clock::now()));
        Reply rep;
        rep.type = r.type;
        rep.size = r.length;
        return rep;
    }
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
    if (loopThread.joinable()) {
        wakeLoop();
        loopThread.join();
    }
    failAllPending("the communicator stopped");
    // Anything still marked as receiving has had its connection finalized or the loop gave up;
    // either way nothing writes into caller memory any more.
    {
        std::vector<std::shared_ptr<PendingReply::State>> rest;
        {
            std::lock_guard lk(pendingMu);
            for (auto& [id, s] : pending) rest.push_back(s);
            pending.clear();
            deadlines.clear();
        }
        for (auto& s : rest) complete(s, fail("request ", s->id, ": the communicator stopped"));
    }
    for (auto& c : conns) {
        c->closeForStop();
        if (!c->fdClosed) {
            ::close(c->fd);
            c->fdClosed = true;
        }
    }
    for (auto& list : channels)
        for (auto& ch : list) {
            std::lock_guard lk(ch->mu);
            ch->broken = true;
            ch->fd.reset();
        }
    {
        std::lock_guard lk(barrierMu);
        barrierBroken = true;
    }
    barrierCv.notify_all();
    if (ringReady) io_uring_queue_exit(&ring);
    ringReady = false;
    if (wakeFd >= 0) ::close(wakeFd);
    wakeFd = -1;
    stopped = true;
}

// ---------------------------------------------------------------------------------------------
// Public surface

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

std::vector<int> Communicator::unjoinedPeers() const { return impl_->joinMissing; }

Status Communicator::join(const ClusterConfig& cluster) {
    impl_->joinMissing.clear();
    Status s = impl_->join(cluster);
    if (!s) {
        // Leave the object destructible and inert.
        for (auto& c : impl_->conns) {
            ::close(c->fd);
            c->fdClosed = true;
        }
        impl_->conns.clear();
        for (auto& list : impl_->channels) list.clear();
        if (impl_->wakeFd >= 0) ::close(impl_->wakeFd);
        impl_->wakeFd = -1;
        impl_->joined = false;
    }
    return s;
}

bool Communicator::peerAlive(int peer) const {
    return impl_->joined && peer >= 0 && peer < size_ && impl_->alive[size_t(peer)].load();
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
        auto& list = impl_->channels[size_t(peer)];
        for (auto& ch : list) {
            if (ch->broken.load() || !ch->mu.try_lock()) continue;
            std::unique_lock lk(ch->mu, std::adopt_lock);
            if (ch->broken.load()) continue;
            return impl_->callDirect(*ch, type, body, options);
        }
        if (options.path == CallPath::kDirect) {
            ChannelClient* pick = nullptr;
            for (auto& ch : list)
                if (!ch->broken.load()) pick = ch.get();
            if (!pick) return fail("rank ", peer, " has no working direct channel");
            std::unique_lock lk(pick->mu, std::defer_lock);
            if (!lk.try_lock_until(Clock::now() + options.timeout))
                return fail("request to rank ", peer, ": timed out waiting for a direct channel");
            if (pick->broken.load()) return fail("rank ", peer, "'s direct channel broke");
            return impl_->callDirect(*pick, type, body, options);
        }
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
        std::lock_guard lk(I.barrierMu);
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
    std::unique_lock lk(I.barrierMu);
    if (!I.barrierCv.wait_until(lk, deadline,
                                [&] { return I.barrierReleased >= epoch || I.barrierBroken; }))
        return fail("barrier ", epoch, " timed out after ", timeout.count(), " ms");
    if (I.barrierReleased < epoch) return fail("barrier ", epoch, ": a rank is gone");
    return {};
}

NetStats Communicator::stats() const {
    const Impl& I = *impl_;
    NetStats st;
    st.rank = rank_;
    st.size = size_;
    if (!I.traffic) return st;
    for (size_t slot = 0; slot < I.slots; ++slot) {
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
            auto& s = I.traffic[(size_t(p) * I.slots + slot) * 2];
            auto& r = I.traffic[(size_t(p) * I.slots + slot) * 2 + 1];
            cell.sent = {s.messages.load(), s.bytes.load()};
            cell.received = {r.messages.load(), r.bytes.load()};
            ts.sent.messages += cell.sent.messages;
            ts.sent.bytes += cell.sent.bytes;
            ts.received.messages += cell.received.messages;
            ts.received.bytes += cell.received.bytes;
            if (cell.sent.messages || cell.received.messages) st.matrix.push_back(cell);
        }
        if (ts.sent.messages || ts.received.messages) st.types.push_back(ts);
        rs.completed = I.requestsDone[slot].load();
        rs.failed = I.requestsFailed[slot].load();
        rs.latency = I.latency[slot]->snapshot();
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
            std::lock_guard lk(I.peersMu);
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
