#include "net/mesh_join.h"

#include <pthread.h>
#include <unistd.h>

#include <algorithm>
#include <functional>
#include <list>
#include <memory>
#include <optional>
#include <string>
#include <thread>

#include "base/thread_annotations.h"
#include "net/auth.h"
#include "net/handshake_slots.h"
#include "net/hello_check.h"
#include "net/message_limits.h"

namespace vmdsm::net {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

namespace {

// What the acceptor thread has accepted and authenticated so far (guarded by mu).
struct AcceptedSet {
    base::Mutex mu;
    base::CondVar cv;
    std::vector<Fd> mesh GUARDED_BY(mu);                                   // by peer
    std::vector<std::vector<std::pair<int, Fd>>> channels GUARDED_BY(mu);  // by peer: (index, fd)
    std::vector<std::optional<PeerEntry>> registered GUARDED_BY(mu);       // rank 0: by peer
    // By peer: its channel count once known (rank 0: its registration; others: the peer
    // table), -1 before; what checkHello holds each Hello against (hello_check.h).
    std::vector<int> channelCount GUARDED_BY(mu);
    size_t accepted GUARDED_BY(mu) = 0;
    size_t expected GUARDED_BY(mu) = SIZE_MAX;  // set once the peer table is known
    size_t registrations GUARDED_BY(mu) = 0;
    bool failed GUARDED_BY(mu) = false;
    std::string error GUARDED_BY(mu);
};

}  // namespace

Result<JoinedMesh> joinMesh(const ClusterConfig& cfg, const CommunicatorOptions& opt,
                            const NetLog& log, std::atomic<uint64_t>& authFailures) {
    const int rank = cfg.rank, size = cfg.size;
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
        if (Status s = writeRendezvousFile(cfg.rendezvousFile, pub); !s) return s.error();
        log("rank 0 listening on %s (published in %s)", pub.toString().c_str(),
            cfg.rendezvousFile.c_str());
    }

    // Acceptor thread: every incoming connection, authenticated one at a time.
    AcceptedSet acc;
    {
        base::MutexLock lk(acc.mu);
        acc.mesh.resize(size_t(size));
        acc.channels.resize(size_t(size));
        acc.registered.resize(size_t(size));
        acc.channelCount.assign(size_t(size), -1);
    }
    // What checkHello needs, under acc.mu.
    auto joinState = [&]() REQUIRES(acc.mu) {
        std::vector<PeerJoinState> peers(static_cast<size_t>(size));
        for (int p = 0; p < size; ++p) {
            PeerJoinState& st = peers[size_t(p)];
            st.mesh = bool(acc.mesh[size_t(p)]);
            st.channels = acc.channelCount[size_t(p)];
            for (const auto& e : acc.channels[size_t(p)]) st.channelIndices.push_back(uint8_t(e.first));
        }
        return peers;
    };
    std::atomic<bool> acceptorQuit{false};
    // One handshake, on its own thread with its own deadline (handshake_slots.h): the
    // handshake, then what the authenticated peer claims, then (rank 0, mesh) its registration.
    HandshakeSlots slots({.helloBytes = kHeaderBytes + kHelloBytes});
    auto serve = [&](Fd fd, uint64_t slot, Deadline handshakeEnd) {
        auto received = acceptHello(fd.get(), rank, size, handshakeEnd);
        if (received) slots.helloReceived(slot);
        Result<Hello> hello = received ? finishAcceptHandshake(fd.get(), secret, *received,
                                                               handshakeEnd)
                                       : Result<Hello>(received.error());
        bool evicted = slots.release(slot);
        auto who = [&] {
            auto a = peerAddress(fd.get());
            return a ? a->toString() : std::string("?");
        };
        if (!hello) {
            authFailures.fetch_add(1);
            log("refused a connection from %s: %s%s", who().c_str(),
                evicted ? "evicted for newer connections from its address while " : "",
                hello.message().c_str());
            return;
        }
        int from = hello->fromRank;
        base::MutexLock lk(acc.mu);
        // Authenticated, but does what it claims fit this cluster? (hello_check.h)
        if (Status fits = checkHello(*hello, rank, size, joinState()); !fits) {
            authFailures.fetch_add(1);
            log("refused an authenticated connection from %s: %s", who().c_str(),
                fits.message().c_str());
            return;
        }
        if (hello->purpose == ConnectionPurpose::kMesh) {
            if (rank == 0) {
                lk.unlock();
                std::vector<std::byte> body;
                auto h = readFrame(fd.get(), boot, body, handshakeDeadline());
                std::span<const std::byte> in(body);
                auto entry = h && h->type == wire_type::kRegister
                                 ? readPeerEntry(in)
                                 : Result<PeerEntry>(fail(h ? "expected a registration"
                                                            : h.message()));
                if (entry) {
                    if (Status ok = checkRegistration(*entry, from); !ok) entry = ok.error();
                }
                if (!entry) {
                    log("rank %d did not register: %s", from, entry.message().c_str());
                    return;
                }
                lk.lock();
                // Two handshakes claiming the same rank may have run at once; checkHello saw
                // neither registered, so the second to get here is refused now.
                if (acc.mesh[size_t(from)]) {
                    authFailures.fetch_add(1);
                    log("refused an authenticated connection from %s: a second registration "
                        "of rank %d", who().c_str(), from);
                    return;
                }
                acc.registered[size_t(from)] = *entry;
                acc.channelCount[size_t(from)] = entry->channels;
                ++acc.registrations;
            }
            acc.mesh[size_t(from)] = std::move(fd);
        } else {
            acc.channels[size_t(from)].emplace_back(hello->channelIndex, std::move(fd));
        }
        ++acc.accepted;
        acc.cv.notify_all();
    };
    std::thread acceptor([&] {
        pthread_setname_np(pthread_self(), "vmdsm-join");
        struct Handshake {
            std::thread thread;
            std::shared_ptr<std::atomic<bool>> done;
        };
        std::list<Handshake> running;
        auto reap = [&](bool all) {
            for (auto it = running.begin(); it != running.end();) {
                if (!all && !it->done->load()) {
                    ++it;
                    continue;
                }
                it->thread.join();
                it = running.erase(it);
            }
        };
        struct Reaper {  // whichever way the loop ends, no handshake thread outlives it
            HandshakeSlots& slots;
            std::function<void(bool)> reap;
            ~Reaper() {
                slots.shutdownAll();
                reap(true);
            }
        } reaper{slots, reap};
        for (;;) {
            reap(false);
            {
                base::MutexLock lk(acc.mu);
                if (acc.accepted >= acc.expected || acc.failed) return;
            }
            if (acceptorQuit.load() || Clock::now() >= deadline) {
                base::MutexLock lk(acc.mu);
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
            auto source = peerAddress(fd->get());
            uint64_t slot = slots.admit(fd->get(), source ? source->host : std::string("?"));
            if (slot == 0) {
                authFailures.fetch_add(1);
                log("refused a connection from %s: too many handshakes in progress from its "
                    "address", source ? source->toString().c_str() : "?");
                continue;
            }
            auto done = std::make_shared<std::atomic<bool>>(false);
            running.push_back(Handshake{
                std::thread([&serve, done, slot, fd = std::move(*fd),
                             end = handshakeDeadline()]() mutable {
                    pthread_setname_np(pthread_self(), "vmdsm-handshake");
                    serve(std::move(fd), slot, end);
                    done->store(true);
                }),
                done});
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
    // Under acc.mu: who has not connected yet and who has, "rank 1 at host:port" each (as far as
    // this rank knows the address; else from the host file, "rank 2 (host:port in the host
    // file)").
    auto describeMissing = [&]() REQUIRES(acc.mu) -> std::string {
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
            if (addr.empty() && size_t(p) < cfg.hostFile.size())
                addr = "(" + cfg.hostFile[size_t(p)].toString() + " in the host file)";
            else if (!addr.empty())
                addr = "at " + addr;
            std::string& list = in ? connected : missing;
            list += (list.empty() ? "" : ", ") + std::string("rank ") + std::to_string(p) +
                    (addr.empty() ? "" : " " + addr);
        }
        return "; never heard from " + (missing.empty() ? std::string("none") : missing) +
               "; connected: " + (connected.empty() ? std::string("none") : connected);
    };
    auto waitAcceptor = [&](auto pred) -> Status {
        base::MutexLock lk(acc.mu);
        if (!acc.cv.wait_until(lk, deadline,
                               [&]() REQUIRES(acc.mu) { return acc.failed || pred(); }))
            return fail(ErrorCode::kTimeout, "rank ", rank, ": timed out after ",
                        opt.joinTimeout.count(), " ms waiting for the other ranks to connect",
                        describeMissing());
        if (acc.failed && !pred())
            return fail(ErrorCode::kTimeout, "rank ", rank, ": ", acc.error, describeMissing());
        return {};
    };

    HostPort coordinator;
    Fd meshTo0;
    if (rank == 0) {
        if (Status s = waitAcceptor([&]() REQUIRES(acc.mu) {
                return acc.registrations == size_t(size - 1);
            });
            !s)
            return s.error();
        entries[0] = self;
        {
            base::MutexLock lk(acc.mu);
            for (int p = 1; p < size; ++p) entries[size_t(p)] = *acc.registered[size_t(p)];
        }
        haveTable = true;
        std::vector<std::byte> tableBody = encodePeerTable(entries);
        size_t expected = size_t(size - 1);
        for (int p = 1; p < size; ++p) expected += entries[size_t(p)].channels;
        {
            base::MutexLock lk(acc.mu);
            acc.expected = expected;
        }
        for (int p = 1; p < size; ++p) {
            MessageHeader h;
            h.type = wire_type::kPeerTable;
            base::MutexLock lk(acc.mu);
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
                return fail(ErrorCode::kNotFound, "rank ", rank, ": could not join rank 0 within ",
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
                last = connectHandshake(fd->get(), secret, hello, handshakeDeadline());
                if (last) {
                    meshTo0 = std::move(*fd);
                    break;
                }
                // Different secrets will not agree by retrying: say so now.
                if (last.code() == ErrorCode::kAuth)
                    return prefixed(last.error(), "rank ", rank, ": rank 0 at ",
                                    coordinator.toString(), ": ");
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
        for (int p = 0; p < size; ++p) {
            if (p == rank) continue;
            if (entries[size_t(p)].channels > limits::kMaxChannelsPerPeer)
                return fail("rank ", rank, ": the peer table gives rank ", p, " ",
                            int(entries[size_t(p)].channels),
                            " channels per peer, beyond the limit of ",
                            limits::kMaxChannelsPerPeer);
            expected += entries[size_t(p)].channels;
        }
        base::MutexLock lk(acc.mu);
        // Channels that arrived before the table are held to their peer's count now.
        for (int p = 0; p < size; ++p) {
            if (p == rank) continue;
            acc.channelCount[size_t(p)] = entries[size_t(p)].channels;
            PeerJoinState st;
            st.channels = acc.channelCount[size_t(p)];
            auto& list = acc.channels[size_t(p)];
            for (size_t i = 0; i < list.size();) {
                if (Status ok = checkHeldChannel(p, uint8_t(list[i].first), st); !ok) {
                    authFailures.fetch_add(1);
                    log("refused an authenticated connection: %s", ok.message().c_str());
                    list.erase(list.begin() + std::ptrdiff_t(i));
                    --acc.accepted;
                    continue;
                }
                ++i;
            }
        }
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
            return prefixed(s.error(), "rank ", rank, " to rank ", p, " at ",
                            addressOf(p).toString(), ": ");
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
    if (Status s = waitAcceptor([&]() REQUIRES(acc.mu) { return acc.accepted >= acc.expected; });
        !s)
        return s.error();
    acceptorQuit = true;
    acceptor.join();
    listener.reset();

    JoinedMesh out;
    out.mesh.resize(size_t(size));
    out.channelsIn.resize(size_t(size));
    base::MutexLock lk(acc.mu);  // the acceptor has ended; this only satisfies the analysis
    for (int p = 0; p < size; ++p) {
        if (p != rank)
            out.mesh[size_t(p)] =
                p < rank ? std::move(meshOut[size_t(p)]) : std::move(acc.mesh[size_t(p)]);
        for (auto& [index, fd] : acc.channels[size_t(p)])
            out.channelsIn[size_t(p)].push_back(std::move(fd));
    }
    out.channelsOut = std::move(channelOut);
    return out;
}

}  // namespace vmdsm::net
