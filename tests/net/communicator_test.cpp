// Communicator tests on loopback with several ranks in one process (each rank its own
// Communicator and loop thread), plus hand-made peers that speak the wire protocol badly.
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <functional>
#include <mutex>
#include <optional>
#include <random>
#include <thread>

#include "net/auth.h"
#include "net/communicator.h"
#include "net/event_loop.h"
#include "net/socket.h"

namespace vmdsm::net {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

const std::vector<uint8_t> kSecret(32, 0x5a);

// Every joined Communicator runs an io_uring loop; where io_uring is blocked (a container's
// seccomp filter, an old kernel) those tests skip and say why, as the userfaultfd ones do.
#define SKIP_WITHOUT_IO_URING()                                              \
    do {                                                                     \
        std::string why = ioUringUnavailableReason();                       \
        if (!why.empty()) GTEST_SKIP() << "io_uring unavailable: " << why;  \
    } while (0)

// N communicators joined into one cluster; setup(rank, comm) registers types before join.
struct LocalCluster {
    std::vector<std::unique_ptr<Communicator>> comms;
    std::mutex logMu;
    std::vector<std::string> logs;

    Status start(int n, const std::function<void(int, Communicator&)>& setup,
                 CommunicatorOptions base = {}) {
        logs.assign(size_t(n), "");
        auto listener = listenOn(HostPort{"127.0.0.1", 0});
        if (!listener) return listener.error();
        auto addr = localAddress(listener->get());
        if (!addr) return addr.error();
        for (int r = 0; r < n; ++r) {
            CommunicatorOptions o = base;
            o.log = [this, r](std::string_view line) {
                std::lock_guard lk(logMu);
                logs[size_t(r)] += std::string(line) + "\n";
            };
            comms.push_back(std::make_unique<Communicator>(o));
            if (setup) setup(r, *comms.back());
        }
        std::vector<Status> st(static_cast<size_t>(n));
        std::vector<std::thread> joiners;
        int lfd = listener->release();
        for (int r = 0; r < n; ++r)
            joiners.emplace_back([&, r] {
                ClusterConfig c;
                c.rank = r;
                c.size = n;
                c.secret = kSecret;
                if (r == 0)
                    c.listenFd = lfd;
                else
                    c.coordinator = *addr;
                st[size_t(r)] = comms[size_t(r)]->join(c);
            });
        for (auto& t : joiners) t.join();
        for (int r = 0; r < n; ++r)
            if (!st[size_t(r)]) return fail("rank ", r, ": ", st[size_t(r)].message());
        return {};
    }
    Communicator& operator[](int r) { return *comms[size_t(r)]; }
    std::string log(int r) {
        std::lock_guard lk(logMu);
        return logs[size_t(r)];
    }
    ~LocalCluster() {
        // Stop in parallel: each stop waits briefly for the peers' goodbyes.
        std::vector<std::thread> t;
        for (auto& c : comms) t.emplace_back([&c] { c->stop(); });
        for (auto& x : t) x.join();
    }
};

template <typename Pred>
bool waitUntil(Pred p, std::chrono::milliseconds timeout = 5000ms) {
    auto end = Clock::now() + timeout;
    while (!p()) {
        if (Clock::now() > end) return false;
        std::this_thread::sleep_for(1ms);
    }
    return true;
}

constexpr MessageType kNote = 16, kEcho = 17, kEchoReply = 18, kBig = 19, kBigReply = 20,
                      kSilent = 21, kBlob = 22;

TEST(Communicator, SingleRankNeedsNoNetwork) {
    SKIP_WITHOUT_IO_URING();
    Communicator c;
    ASSERT_TRUE(c.registerType(kNote, "note", 16));
    ClusterConfig cfg;
    ASSERT_TRUE(c.join(cfg));
    EXPECT_EQ(c.size(), 1);
    EXPECT_TRUE(c.barrier(100ms));
    EXPECT_FALSE(c.send(0, kNote, std::span<const std::byte>()));  // no sending to self
    EXPECT_FALSE(c.registerType(kEcho, "late", 16));              // registration is closed
}

// The probe the skips rely on says what the loop will find: a join (which starts the loop) works
// exactly when the probe finds io_uring usable, and otherwise fails naming io_uring.
TEST(Communicator, IoUringProbeAgreesWithTheLoop) {
    const std::string why = ioUringUnavailableReason();
    CommunicatorOptions o;
    o.log = [](std::string_view) {};
    Communicator c(o);
    ClusterConfig single;
    Status s = c.join(single);
    if (why.empty()) {
        EXPECT_TRUE(s) << s.message();
    } else {
        ASSERT_FALSE(s);
        EXPECT_NE(s.message().find("io_uring"), std::string::npos) << s.message();
    }
}

TEST(Communicator, RegistrationRules) {
    Communicator c;
    EXPECT_FALSE(c.registerType(3, "reserved", 16));
    EXPECT_FALSE(c.registerType(kMaxMessageType + 1, "too high", 16));
    EXPECT_TRUE(c.registerType(kNote, "note", 16));
    EXPECT_FALSE(c.registerType(kNote, "twice", 16));
}

TEST(Communicator, MessagesReachHandlersWithScatterGather) {
    SKIP_WITHOUT_IO_URING();
    LocalCluster cl;
    std::mutex mu;
    std::vector<std::string> got;  // "to<-from:body"
    ASSERT_TRUE(cl.start(3, [&](int r, Communicator& c) {
        ASSERT_TRUE(c.registerType(kNote, "note", 100, [&, r](const Message& m) {
            std::lock_guard lk(mu);
            got.push_back(std::to_string(r) + "<-" + std::to_string(m.peer) + ":" +
                          std::string(reinterpret_cast<const char*>(m.body.data()), m.body.size()));
        }));
    }));
    for (int r = 0; r < 3; ++r)
        for (int p = 0; p < 3; ++p) {
            if (p == r) continue;
            std::string a = "hello ", b = "from ", c = std::to_string(r);
            ConstBuffer pieces[] = {{a.data(), a.size()}, {b.data(), b.size()}, {c.data(), c.size()}};
            ASSERT_TRUE(cl[r].send(p, kNote, pieces));
        }
    ASSERT_TRUE(waitUntil([&] {
        std::lock_guard lk(mu);
        return got.size() == 6;
    }));
    std::sort(got.begin(), got.end());
    EXPECT_EQ(got[0], "0<-1:hello from 1");
    EXPECT_EQ(got[5], "2<-1:hello from 1");
    // Bounds are checked before sending: the peer would refuse it.
    std::vector<std::byte> tooBig(101);
    auto s = cl[0].send(1, kNote, tooBig);
    ASSERT_FALSE(s);
    EXPECT_NE(s.message().find("exceeds"), std::string::npos);
    EXPECT_FALSE(cl[0].send(1, 99, std::span<const std::byte>()));  // unregistered type
}

TEST(Communicator, ConcurrentSendersNeverInterleave) {
    SKIP_WITHOUT_IO_URING();
    LocalCluster cl;
    constexpr int kThreads = 4, kPerThread = 300;
    std::mutex mu;
    std::vector<int> nextSeq(kThreads, 0);
    std::atomic<int> bad{0}, count{0};
    ASSERT_TRUE(cl.start(2, [&](int, Communicator& c) {
        ASSERT_TRUE(c.registerType(kBlob, "blob", 1 << 20, [&](const Message& m) {
            // body: u32 thread, u32 seq, then bytes f(thread, seq, i)
            uint32_t t = 0, s = 0;
            if (m.body.size() < 8) {
                ++bad;
                return;
            }
            std::memcpy(&t, m.body.data(), 4);
            std::memcpy(&s, m.body.data() + 4, 4);
            bool ok = t < kThreads;
            for (size_t i = 8; ok && i < m.body.size(); ++i)
                ok = m.body[i] == std::byte(uint8_t(t * 31 + s + i));
            std::lock_guard lk(mu);
            if (!ok || int(s) != nextSeq[t]) ++bad;
            if (t < kThreads) nextSeq[t] = int(s) + 1;
            // A receiver slower than the senders, so sockets fill and senders queue up.
            if (++count % 8 == 0) std::this_thread::sleep_for(200us);
        }));
    }));
    std::vector<std::thread> senders;
    for (uint32_t t = 0; t < kThreads; ++t)
        senders.emplace_back([&, t] {
            std::mt19937 rng(t);
            std::vector<uint8_t> buf;
            for (uint32_t s = 0; s < kPerThread; ++s) {
                size_t n = 8 + (rng() % 4 == 0 ? rng() % (300 << 10) : rng() % 2000);
                buf.resize(n);
                std::memcpy(buf.data(), &t, 4);
                std::memcpy(buf.data() + 4, &s, 4);
                for (size_t i = 8; i < n; ++i) buf[i] = uint8_t(t * 31 + s + i);
                // Two gather pieces split at a random point.
                size_t cut = rng() % n;
                ConstBuffer pieces[] = {{buf.data(), cut}, {buf.data() + cut, n - cut}};
                ASSERT_TRUE(cl[1].send(0, kBlob, pieces));
            }
        });
    for (auto& s : senders) s.join();
    ASSERT_TRUE(waitUntil([&] { return count.load() == kThreads * kPerThread; }, 20000ms))
        << count.load();
    EXPECT_EQ(bad.load(), 0);
    // Both ways of sharing a full socket happened: a sender waiting for space as the writer,
    // and others queueing behind it.
    auto sst = cl[1].stats();
    EXPECT_GT(sst.sendsBlocked, 0u);
    EXPECT_GT(sst.bytesQueued, 0u);
    auto st = cl[0].stats();
    bool found = false;
    for (const auto& t : st.types)
        if (t.type == kBlob) {
            found = true;
            EXPECT_EQ(t.received.messages, uint64_t(kThreads * kPerThread));
        }
    EXPECT_TRUE(found);
}

// Echo server on every rank; bulk server answering 32 KB of a pattern.
void echoSetup(int, Communicator& c) {
    ASSERT_TRUE(c.registerType(kEcho, "echo", 1024, [&c](const Message& m) {
        ConstBuffer b(m.body);
        ASSERT_TRUE(c.reply(m, kEchoReply, Buffers(&b, 1)));
    }));
    ASSERT_TRUE(c.registerType(kEchoReply, "echo-reply", 1024));
    ASSERT_TRUE(c.registerType(kBig, "big", 16, [&c](const Message& m) {
        uint64_t seed = 0, n = 32768;
        std::memcpy(&seed, m.body.data(), 8);
        if (m.body.size() == 16) std::memcpy(&n, m.body.data() + 8, 8);
        if (seed == 999) {
            ASSERT_TRUE(c.replyError(m.from, "brick 999 is not mine"));
            return;
        }
        std::vector<uint8_t> data(n);
        for (size_t i = 0; i < n; ++i) data[i] = uint8_t(seed + i * 3);
        ConstBuffer b(data.data(), data.size());
        ASSERT_TRUE(c.reply(m, kBigReply, Buffers(&b, 1)));
    }));
    ASSERT_TRUE(c.registerType(kBigReply, "big-reply", 1 << 20));
    ASSERT_TRUE(c.registerType(kSilent, "silent", 16, [](const Message&) {}));
}

TEST(Communicator, CallOnBothPathsWithReplyIntoBuffer) {
    SKIP_WITHOUT_IO_URING();
    LocalCluster cl;
    ASSERT_TRUE(cl.start(2, echoSetup));
    for (CallPath path : {CallPath::kLoop, CallPath::kDirect, CallPath::kAuto}) {
        SCOPED_TRACE(int(path));
        CallOptions o;
        o.path = path;
        std::string text = "ping";
        ConstBuffer b(text.data(), text.size());
        auto r = cl[1].call(0, kEcho, Buffers(&b, 1), o);
        ASSERT_TRUE(r) << r.message();
        EXPECT_EQ(r->type, kEchoReply);
        EXPECT_EQ(std::string(reinterpret_cast<const char*>(r->body.data()), r->size), "ping");
        // 32 KB straight into our buffer.
        std::vector<uint8_t> dst(32768, 0);
        uint64_t seed = 42;
        ConstBuffer sb(&seed, 8);
        o.replyInto = dst.data();
        o.replyCapacity = dst.size();
        auto big = cl[1].call(0, kBig, Buffers(&sb, 1), o);
        ASSERT_TRUE(big) << big.message();
        EXPECT_EQ(big->size, 32768u);
        EXPECT_TRUE(big->body.empty());
        bool same = true;
        for (size_t i = 0; i < dst.size(); ++i) same &= dst[i] == uint8_t(seed + i * 3);
        EXPECT_TRUE(same);
        // A reply that does not fit fails the request, not the connection.
        uint64_t req[2] = {7, 40000};
        ConstBuffer rb(req, 16);
        auto tooBig = cl[1].call(0, kBig, Buffers(&rb, 1), o);
        ASSERT_FALSE(tooBig);
        EXPECT_NE(tooBig.message().find("does not fit"), std::string::npos) << tooBig.message();
        // The owner's error reply becomes our error.
        uint64_t nine = 999;
        ConstBuffer nb(&nine, 8);
        auto err = cl[1].call(0, kBig, Buffers(&nb, 1), o);
        ASSERT_FALSE(err);
        EXPECT_NE(err.message().find("brick 999 is not mine"), std::string::npos) << err.message();
        // And the connection still works.
        auto again = cl[1].call(0, kBig, Buffers(&sb, 1), o);
        EXPECT_TRUE(again) << again.message();
    }
    EXPECT_TRUE(cl[0].peerAlive(1));
    auto st = cl[1].stats();
    ASSERT_FALSE(st.requests.empty());
    uint64_t completed = 0;
    for (const auto& r : st.requests) completed += r.completed;
    EXPECT_GE(completed, 9u);  // echo, 32 KB, and the one after the errors, per path
    std::string text = st.format();
    EXPECT_NE(text.find("echo"), std::string::npos);
    EXPECT_NE(text.find("request latency"), std::string::npos);
}

TEST(Communicator, ManyRequestsInFlightAndCallbacks) {
    SKIP_WITHOUT_IO_URING();
    LocalCluster cl;
    ASSERT_TRUE(cl.start(3, echoSetup));
    std::vector<std::vector<uint8_t>> bufs(32, std::vector<uint8_t>(32768));
    std::vector<PendingReply> waits;
    for (int i = 0; i < 32; ++i) {
        uint64_t seed = uint64_t(i);
        ConstBuffer b(&seed, 8);
        RequestOptions o;
        o.replyInto = bufs[size_t(i)].data();
        o.replyCapacity = 32768;
        auto h = cl[0].requestAsync(1 + i % 2, kBig, Buffers(&b, 1), o);
        ASSERT_TRUE(h) << h.message();
        waits.push_back(std::move(*h));
    }
    for (int i = 0; i < 32; ++i) {
        auto r = waits[size_t(i)].wait();
        ASSERT_TRUE(r) << r.message();
        EXPECT_EQ(bufs[size_t(i)][100], uint8_t(i + 300));
    }
    std::atomic<int> done{0};
    for (int i = 0; i < 50; ++i) {
        std::string s = "cb" + std::to_string(i);
        ConstBuffer b(s.data(), s.size());
        ASSERT_TRUE(cl[2].request(0, kEcho, Buffers(&b, 1), {}, [&, s](Result<Reply> r) {
            EXPECT_TRUE(r);
            if (r) {
                EXPECT_EQ(std::string(reinterpret_cast<const char*>(r->body.data()), r->size), s);
            }
            ++done;
        }));
    }
    EXPECT_TRUE(waitUntil([&] { return done.load() == 50; }));
}

TEST(Communicator, RequestsTimeOutInsteadOfHanging) {
    SKIP_WITHOUT_IO_URING();
    LocalCluster cl;
    ASSERT_TRUE(cl.start(2, echoSetup));
    uint64_t x = 1;
    ConstBuffer b(&x, 8);
    for (CallPath path : {CallPath::kLoop, CallPath::kDirect}) {
        CallOptions o;
        o.path = path;
        o.timeout = 150ms;
        auto t0 = Clock::now();
        auto r = cl[0].call(1, kSilent, Buffers(&b, 1), o);
        auto took = Clock::now() - t0;
        ASSERT_FALSE(r);
        EXPECT_NE(r.message().find("timed out"), std::string::npos) << r.message();
        EXPECT_GE(took, 140ms);
        EXPECT_LT(took, 2000ms);
    }
    std::atomic<bool> fired{false};
    RequestOptions o;
    o.timeout = 100ms;
    ASSERT_TRUE(cl[0].request(1, kSilent, Buffers(&b, 1), o, [&](Result<Reply> r) {
        EXPECT_FALSE(r);
        fired = true;
    }));
    EXPECT_TRUE(waitUntil([&] { return fired.load(); }, 3000ms));
    // The direct channel is still good after a timeout.
    CallOptions d;
    d.path = CallPath::kDirect;
    std::string text = "after";
    ConstBuffer tb(text.data(), text.size());
    auto r = cl[0].call(1, kEcho, Buffers(&tb, 1), d);
    EXPECT_TRUE(r) << r.message();
}

TEST(Communicator, DeferredReplyFromAnotherThread) {
    SKIP_WITHOUT_IO_URING();
    LocalCluster cl;
    std::mutex mu;
    std::vector<ReplyAddress> parked;
    ASSERT_TRUE(cl.start(2, [&](int, Communicator& c) {
        ASSERT_TRUE(c.registerType(kEcho, "park", 16, [&](const Message& m) {
            std::lock_guard lk(mu);
            parked.push_back(m.from);
        }));
        ASSERT_TRUE(c.registerType(kEchoReply, "parked-reply", 16));
    }));
    std::thread answerer([&] {
        ASSERT_TRUE(waitUntil([&] {
            std::lock_guard lk(mu);
            return parked.size() == 2;
        }));
        std::lock_guard lk(mu);
        for (auto& a : parked) {
            uint64_t v = a.requestId;
            ConstBuffer b(&v, 8);
            EXPECT_TRUE(cl[0].reply(a, kEchoReply, Buffers(&b, 1)));
        }
    });
    CallOptions loop, direct;
    loop.path = CallPath::kLoop;
    direct.path = CallPath::kDirect;
    auto h = cl[1].requestAsync(0, kEcho, {}, loop);
    ASSERT_TRUE(h);
    auto r2 = cl[1].call(0, kEcho, {}, direct);
    auto r1 = h->wait();
    answerer.join();
    ASSERT_TRUE(r1) << r1.message();
    ASSERT_TRUE(r2) << r2.message();
    EXPECT_EQ(r1->size, 8u);
}

TEST(Communicator, BarrierAcrossRanks) {
    SKIP_WITHOUT_IO_URING();
    LocalCluster cl;
    ASSERT_TRUE(cl.start(4, nullptr));
    std::atomic<int> phase{0};
    std::vector<std::thread> t;
    std::atomic<int> errors{0};
    for (int r = 0; r < 4; ++r)
        t.emplace_back([&, r] {
            for (int i = 0; i < 20; ++i) {
                if (r == i % 4) std::this_thread::sleep_for(2ms);
                phase.fetch_add(1);
                if (!cl[r].barrier(5000ms)) ++errors;
                // Nobody passes barrier i before all four arrived at it.
                if (phase.load() < 4 * (i + 1)) ++errors;
                if (!cl[r].barrier(5000ms)) ++errors;
            }
        });
    for (auto& x : t) x.join();
    EXPECT_EQ(errors.load(), 0);
}

TEST(Communicator, BarrierSurvivesALeaverButFailsWhenARankIsMissing) {
    SKIP_WITHOUT_IO_URING();
    for (int round = 0; round < 20; ++round) {
        LocalCluster cl;
        ASSERT_TRUE(cl.start(3, nullptr));
        // Everybody passes the barrier; rank 1 leaves at once. Ranks 0 and 2 must still pass
        // (rank 1's Bye may reach rank 2 before rank 0's release does).
        std::vector<std::thread> t;
        std::atomic<int> errors{0};
        for (int r = 0; r < 3; ++r)
            t.emplace_back([&, r] {
                if (!cl[r].barrier(5000ms)) ++errors;
                if (r == 1) cl[1].stop();
            });
        for (auto& x : t) x.join();
        ASSERT_EQ(errors.load(), 0) << "round " << round;
        // Now rank 1 is gone: the next barrier fails on both, promptly.
        auto t0 = Clock::now();
        Status b2;
        std::thread other([&] { b2 = cl[2].barrier(10000ms); });
        Status b0 = cl[0].barrier(10000ms);
        other.join();
        EXPECT_FALSE(b0);
        EXPECT_FALSE(b2);
        EXPECT_LT(Clock::now() - t0, 5000ms);
    }
}

TEST(Communicator, StoppedPeerIsReportedAndPendingRequestsFail) {
    SKIP_WITHOUT_IO_URING();
    // Declared before the cluster: its peer-lost callback may still run while the cluster
    // stops at the end of the test (the other ranks leaving), so these must outlive it.
    std::atomic<int> lostPeer{-1};
    std::string reason;
    std::mutex mu;
    LocalCluster cl;
    ASSERT_TRUE(cl.start(3, [&](int r, Communicator& c) {
        echoSetup(r, c);
        if (r == 0)
            c.onPeerLost([&](int p, std::string_view why) {
                std::lock_guard lk(mu);
                reason = std::string(why);
                lostPeer = p;
            });
    }));
    uint64_t x = 1;
    ConstBuffer b(&x, 8);
    RequestOptions o;
    o.timeout = 30000ms;
    auto pending = cl[0].requestAsync(2, kSilent, Buffers(&b, 1), o);
    ASSERT_TRUE(pending);
    std::thread directCaller([&] {
        CallOptions d;
        d.path = CallPath::kDirect;
        d.timeout = 30000ms;
        auto r = cl[0].call(2, kSilent, Buffers(&b, 1), d);
        EXPECT_FALSE(r);
    });
    std::this_thread::sleep_for(50ms);
    auto t0 = Clock::now();
    cl[2].stop();
    auto r = pending->wait();
    directCaller.join();
    EXPECT_LT(Clock::now() - t0, 5000ms);
    ASSERT_FALSE(r);
    EXPECT_NE(r.message().find("rank 2"), std::string::npos) << r.message();
    ASSERT_TRUE(waitUntil([&] { return lostPeer.load() == 2; }));
    {
        std::lock_guard lk(mu);
        EXPECT_NE(reason.find("left"), std::string::npos) << reason;
    }
    EXPECT_FALSE(cl[0].peerAlive(2));
    EXPECT_FALSE(cl[0].send(2, kSilent, std::span<const std::byte>()));
    // The others carry on.
    std::string text = "still here";
    ConstBuffer tb(text.data(), text.size());
    EXPECT_TRUE(cl[0].call(1, kEcho, Buffers(&tb, 1)));
    auto st = cl[0].stats();
    for (const auto& p : st.peers)
        if (p.peer == 2) {
            EXPECT_FALSE(p.connected);
        }
}

// dropPeer(): a peer that is connected but useless (a hung worker) is given up on by hand. It is
// reported lost with the reason given, requests waiting on it (loop and direct path) fail at
// once instead of at their timeout, sends to it fail, and the others carry on.
TEST(Communicator, DroppedPeerIsReportedLostAndPendingRequestsFailAtOnce) {
    SKIP_WITHOUT_IO_URING();
    // Declared before the cluster: its peer-lost callback may still run while the cluster
    // stops at the end of the test (the other ranks leaving), so these must outlive it.
    std::atomic<int> lostPeer{-1};
    std::string reason;
    std::mutex mu;
    LocalCluster cl;
    ASSERT_TRUE(cl.start(3, [&](int r, Communicator& c) {
        echoSetup(r, c);
        if (r == 0)
            c.onPeerLost([&](int p, std::string_view why) {
                std::lock_guard lk(mu);
                reason = std::string(why);
                lostPeer = p;
            });
    }));
    uint64_t x = 1;
    ConstBuffer b(&x, 8);
    RequestOptions o;
    o.timeout = 30000ms;
    auto pending = cl[0].requestAsync(2, kSilent, Buffers(&b, 1), o);
    ASSERT_TRUE(pending);
    std::thread directCaller([&] {
        CallOptions d;
        d.path = CallPath::kDirect;
        d.timeout = 30000ms;
        auto r = cl[0].call(2, kSilent, Buffers(&b, 1), d);
        EXPECT_FALSE(r);
    });
    std::this_thread::sleep_for(50ms);
    auto t0 = Clock::now();
    cl[0].dropPeer(2, "found hung (test)");
    auto r = pending->wait();
    directCaller.join();
    EXPECT_LT(Clock::now() - t0, 2000ms);
    ASSERT_FALSE(r);
    ASSERT_TRUE(waitUntil([&] { return lostPeer.load() == 2; }));
    {
        std::lock_guard lk(mu);
        EXPECT_EQ(reason, "found hung (test)");
    }
    EXPECT_FALSE(cl[0].peerAlive(2));
    EXPECT_FALSE(cl[0].send(2, kSilent, std::span<const std::byte>()));
    cl[0].dropPeer(2, "again");  // idempotent
    std::string text = "still here";
    ConstBuffer tb(text.data(), text.size());
    EXPECT_TRUE(cl[0].call(1, kEcho, Buffers(&tb, 1)));
}

TEST(Communicator, SlowPeerGetsBackpressureNotUnboundedBuffering) {
    SKIP_WITHOUT_IO_URING();
    LocalCluster cl;
    std::mutex gate;
    std::unique_lock<std::mutex> closed(gate);  // rank 1's handler blocks until we unlock
    std::atomic<int> received{0};
    CommunicatorOptions o;
    o.sendQueueBytes = 256 << 10;
    o.sendTimeout = 200ms;
    ASSERT_TRUE(cl.start(2, [&](int, Communicator& c) {
        ASSERT_TRUE(c.registerType(kBlob, "blob", 1 << 20, [&](const Message&) {
            std::lock_guard lk(gate);
            ++received;
        }));
    }, o));
    std::vector<std::byte> blob(64 << 10);
    int sent = 0;
    Status last;
    auto t0 = Clock::now();
    for (int i = 0; i < 2000; ++i) {
        last = cl[0].send(1, kBlob, blob);
        if (!last) break;
        ++sent;
    }
    auto took = Clock::now() - t0;
    ASSERT_FALSE(last) << "2000 x 64 KiB went out without backpressure";
    EXPECT_NE(last.message().find("queue full"), std::string::npos) << last.message();
    EXPECT_LT(took, 10000ms);
    auto st = cl[0].stats();
    EXPECT_GT(st.sendQueueFullWaits, 0u);
    // Kernel buffers plus our bound: far less than the 125 MiB we tried to send.
    EXPECT_LT(size_t(sent) * blob.size(), size_t(64) << 20);
    closed.unlock();
    ASSERT_TRUE(waitUntil([&] { return received.load() == sent; }, 10000ms)) << received.load();
    EXPECT_TRUE(cl[0].send(1, kBlob, blob));
}

TEST(Communicator, RefusesCallsOnTheLoopThread) {
    SKIP_WITHOUT_IO_URING();
    LocalCluster cl;
    std::atomic<int> outcome{0};
    ASSERT_TRUE(cl.start(2, [&](int r, Communicator& c) {
        echoSetup(r, c);
        ASSERT_TRUE(c.registerType(kNote, "note", 16, [&c, &outcome](const Message& m) {
            auto r2 = c.call(m.peer, kEcho, {});
            auto b = c.barrier(10ms);
            outcome = (!r2 && !b) ? 1 : 2;
        }));
    }));
    ASSERT_TRUE(cl[0].send(1, kNote, std::span<const std::byte>()));
    ASSERT_TRUE(waitUntil([&] { return outcome.load() != 0; }));
    EXPECT_EQ(outcome.load(), 1);
}

// ---- hostile peers ----

// Plays rank 0 by hand (listening, handshake, peer table) so the test controls every byte the
// real rank 1 receives afterwards.
struct FakeRankZero {
    Fd listener;
    HostPort address;
    Fd conn;

    FakeRankZero() {
        auto l = listenOn(HostPort{"127.0.0.1", 0});
        EXPECT_TRUE(l);
        listener = std::move(*l);
        address = *localAddress(listener.get());
    }
    // Accepts rank 1, authenticates it, reads its registration and sends the peer table.
    Status admit(const std::vector<uint8_t>& secret) {
        auto deadline = Clock::now() + 5s;
        auto fd = acceptBefore(listener.get(), deadline);
        if (!fd) return fd.error();
        auto hello = acceptHandshake(fd->get(), secret, 0, 2, deadline);
        if (!hello) return hello.error();
        TypeTable boot;
        boot.add(wire_type::kRegister, "register", 300);
        std::vector<std::byte> body;
        auto h = readFrame(fd->get(), boot, body, deadline);
        if (!h) return h.error();
        // Peer table: 2 ranks; entries: port, channels (0), host length, host.
        std::vector<std::byte> table = {std::byte{2}, std::byte{0}, std::byte{0}, std::byte{0}};
        auto entry = [&](uint16_t port) {
            std::string host = "127.0.0.1";
            table.push_back(std::byte(port));
            table.push_back(std::byte(port >> 8));
            table.push_back(std::byte{0});
            table.push_back(std::byte(host.size()));
            for (char ch : host) table.push_back(std::byte(ch));
        };
        entry(address.port);
        entry(1);
        MessageHeader th;
        th.type = wire_type::kPeerTable;
        VMDSM_TRY(writeFrame(fd->get(), th, table, deadline));
        conn = std::move(*fd);
        return {};
    }
    void sendRaw(const std::vector<std::byte>& b) {
        ASSERT_EQ(::write(conn.get(), b.data(), b.size()), ssize_t(b.size()));
    }
};

std::vector<std::byte> rawHeader(uint32_t len, uint16_t type, uint8_t flags = 0,
                                 uint8_t version = kWireVersion, uint64_t id = 0) {
    MessageHeader h;
    h.length = len;
    h.type = type;
    h.flags = flags;
    h.version = version;
    h.requestId = id;
    std::vector<std::byte> b(kHeaderBytes);
    encodeHeader(h, b.data());
    return b;
}

struct HostileCase {
    const char* name;
    std::vector<std::byte> bytes;
    const char* expect;  // substring of the logged reason
};

TEST(Communicator, MalformedFramesCloseTheConnectionAndTheProcessLives) {
    SKIP_WITHOUT_IO_URING();
    std::vector<HostileCase> cases = {
        {"bad version", rawHeader(0, kNote, 0, 9), "wire version"},
        {"unknown type", rawHeader(0, 555), "type 555"},
        {"oversized", rawHeader(1u << 31, kNote), "exceeds its bound"},
        {"bad flags", rawHeader(0, kNote, 0x80), "flags"},
        {"reply without id", rawHeader(0, kEchoReply, kFlagReply), "request id 0"},
        {"no handler", rawHeader(0, kEchoReply), "no handler"},
        {"handshake type after join", rawHeader(kHelloBytes, wire_type::kHello), "not allowed"},
        {"truncated", rawHeader(10, kNote), "closed by the peer"},
    };
    for (auto& hc : cases) {
        SCOPED_TRACE(hc.name);
        FakeRankZero fake;
        std::string logged;
        std::mutex mu;
        std::atomic<bool> lost{false};
        std::string lostWhy;
        CommunicatorOptions o;
        o.channelsPerPeer = 0;
        o.log = [&](std::string_view l) {
            std::lock_guard lk(mu);
            logged += std::string(l) + "\n";
        };
        Communicator real(o);
        std::atomic<int> handled{0};
        ASSERT_TRUE(real.registerType(kNote, "note", 64, [&](const Message&) { ++handled; }));
        ASSERT_TRUE(real.registerType(kEchoReply, "reply-only", 64));
        real.onPeerLost([&](int, std::string_view why) {
            std::lock_guard lk(mu);
            lostWhy = std::string(why);
            lost = true;
        });
        ClusterConfig c;
        c.rank = 1;
        c.size = 2;
        c.secret = kSecret;
        c.coordinator = fake.address;
        Status admitted;
        std::thread t([&] { admitted = fake.admit(kSecret); });
        Status joined = real.join(c);
        t.join();
        ASSERT_TRUE(admitted) << admitted.message();
        ASSERT_TRUE(joined) << joined.message();
        // One good message first: it must be delivered.
        auto good = rawHeader(3, kNote);
        good.insert(good.end(), {std::byte{1}, std::byte{2}, std::byte{3}});
        fake.sendRaw(good);
        ASSERT_TRUE(waitUntil([&] { return handled.load() == 1; }));
        fake.sendRaw(hc.bytes);
        if (std::string(hc.name) == "truncated") fake.conn.reset();
        ASSERT_TRUE(waitUntil([&] { return lost.load(); })) << "connection not closed";
        {
            std::lock_guard lk(mu);
            EXPECT_NE(lostWhy.find(hc.expect), std::string::npos) << lostWhy;
            EXPECT_NE(logged.find("lost rank 0"), std::string::npos) << logged;
        }
        EXPECT_EQ(handled.load(), 1);
        EXPECT_FALSE(real.peerAlive(0));
        // The fake sees the connection closed.
        if (fake.conn) {
            char buf[64];
            ::shutdown(fake.conn.get(), SHUT_WR);
            ssize_t n;
            do n = ::read(fake.conn.get(), buf, sizeof buf); while (n > 0);
            EXPECT_LE(n, 0);
        }
        real.stop();
    }
}

TEST(Communicator, UnauthenticatedConnectionsAreRefusedDuringJoin) {
    SKIP_WITHOUT_IO_URING();
    // Rank 0 joins a 2-rank cluster; before the real rank 1 arrives, an intruder without the
    // secret connects twice (garbage, then a well-formed hello with a wrong secret).
    auto listener = listenOn(HostPort{"127.0.0.1", 0});
    ASSERT_TRUE(listener);
    auto addr = *localAddress(listener->get());
    std::mutex mu;
    std::string logged;
    CommunicatorOptions o;
    o.log = [&](std::string_view l) {
        std::lock_guard lk(mu);
        logged += std::string(l) + "\n";
    };
    o.handshakeTimeout = 1000ms;
    Communicator r0(o), r1(o);
    ClusterConfig c0;
    c0.rank = 0;
    c0.size = 2;
    c0.secret = kSecret;
    c0.listenFd = listener->release();
    Status j0;
    std::thread t0([&] { j0 = r0.join(c0); });
    {
        auto fd = connectTo(addr, Clock::now() + 2s);
        ASSERT_TRUE(fd);
        const char junk[] = "\x00\x00\x01\x00garbage garbage garbage";
        ASSERT_GT(::write(fd->get(), junk, sizeof junk), 0);
        char b;
        EXPECT_LE(::read(fd->get(), &b, 1), 0);  // closed on us
    }
    {
        auto fd = connectTo(addr, Clock::now() + 2s);
        ASSERT_TRUE(fd);
        Hello h;
        h.clusterSize = 2;
        h.fromRank = 1;
        h.toRank = 0;
        h.nonce = randomNonce();
        std::vector<uint8_t> wrong(32, 1);
        Status s = connectHandshake(fd->get(), wrong, h, Clock::now() + 2s);
        EXPECT_FALSE(s);
    }
    ClusterConfig c1;
    c1.rank = 1;
    c1.size = 2;
    c1.secret = kSecret;
    c1.coordinator = addr;
    Status j1 = r1.join(c1);
    t0.join();
    ASSERT_TRUE(j0) << j0.message();
    ASSERT_TRUE(j1) << j1.message();
    std::thread b1([&] { EXPECT_TRUE(r1.barrier(2000ms)); });
    EXPECT_TRUE(r0.barrier(2000ms));
    b1.join();
    EXPECT_EQ(r0.stats().authFailures, 2u);
    std::lock_guard lk(mu);
    EXPECT_NE(logged.find("refused a connection"), std::string::npos) << logged;
}

// A peer that holds the secret but claims what does not fit the cluster (a
// channel index beyond its count, a channel of a rank that has not registered, a mesh
// connection with a channel index, a registration of 200 channels, a rank beyond the size) is
// refused with a logged reason before it is counted, and the real ranks still join. Before,
// the forged channel was counted towards the join and rank 0 stopped accepting one short.
TEST(Communicator, ForgedButAuthenticatedHellosAreRefusedAndTheRealRanksJoin) {
    SKIP_WITHOUT_IO_URING();
    auto listener = listenOn(HostPort{"127.0.0.1", 0});
    ASSERT_TRUE(listener);
    auto addr = *localAddress(listener->get());
    std::mutex mu;
    std::string logged;
    CommunicatorOptions o;
    o.log = [&](std::string_view l) {
        std::lock_guard lk(mu);
        logged += std::string(l) + "\n";
    };
    o.joinTimeout = 20000ms;
    o.handshakeTimeout = 2000ms;
    Communicator r0(o), r1(o), r2(o);
    ClusterConfig c[3];
    for (int r = 0; r < 3; ++r) {
        c[r].rank = r;
        c[r].size = 3;
        c[r].secret = kSecret;
        if (r > 0) c[r].coordinator = addr;
    }
    c[0].listenFd = listener->release();
    Status j0, j1, j2;
    std::thread t0([&] { j0 = r0.join(c[0]); });
    // Each forgery authenticates (it has the secret) and is then closed by rank 0.
    auto forge = [&](int from, ConnectionPurpose purpose, int index,
                     const std::optional<PeerEntry>& registration = std::nullopt) {
        auto fd = connectTo(addr, Clock::now() + 2s);
        ASSERT_TRUE(fd);
        Hello h;
        h.clusterSize = 3;
        h.fromRank = from;
        h.toRank = 0;
        h.purpose = purpose;
        h.channelIndex = uint8_t(index);
        h.nonce = randomNonce();
        Status s = connectHandshake(fd->get(), kSecret, h, Clock::now() + 2s);
        if (from >= 3) {  // refused inside the handshake already
            EXPECT_FALSE(s);
            return;
        }
        ASSERT_TRUE(s) << s.message();
        if (registration) {
            std::vector<std::byte> body;
            appendPeerEntry(body, *registration);
            MessageHeader mh;
            mh.type = wire_type::kRegister;
            ASSERT_TRUE(writeFrame(fd->get(), mh, body, Clock::now() + 2s));
        }
        char b;
        EXPECT_LE(::read(fd->get(), &b, 1), 0) << "rank 0 kept a forged connection";
    };
    forge(1, ConnectionPurpose::kChannel, 5);  // a channel of a rank that has not registered
    forge(1, ConnectionPurpose::kMesh, 3);     // a mesh connection with a channel index
    forge(2, ConnectionPurpose::kMesh, 0, PeerEntry{"127.0.0.1", 4000, 200});  // 200 channels
    forge(9, ConnectionPurpose::kMesh, 0);     // a rank beyond the size
    std::thread t1([&] { j1 = r1.join(c[1]); });
    std::thread t2([&] { j2 = r2.join(c[2]); });
    t0.join();
    t1.join();
    t2.join();
    ASSERT_TRUE(j0) << j0.message();
    ASSERT_TRUE(j1) << j1.message();
    ASSERT_TRUE(j2) << j2.message();
    std::thread b1([&] { EXPECT_TRUE(r1.barrier(5000ms)); });
    std::thread b2([&] { EXPECT_TRUE(r2.barrier(5000ms)); });
    EXPECT_TRUE(r0.barrier(5000ms));
    b1.join();
    b2.join();
    EXPECT_GE(r0.stats().authFailures, 3u);
    std::lock_guard lk(mu);
    EXPECT_NE(logged.find("channel 5 from rank 1, which has not registered"), std::string::npos)
        << logged;
    EXPECT_NE(logged.find("channel index 3"), std::string::npos) << logged;
    EXPECT_NE(logged.find("200 channels"), std::string::npos) << logged;
    EXPECT_NE(logged.find("from rank 9"), std::string::npos) << logged;
    r1.stop();
    r2.stop();
    r0.stop();
}

TEST(Communicator, WrongSecretCannotJoin) {
    SKIP_WITHOUT_IO_URING();
    auto listener = listenOn(HostPort{"127.0.0.1", 0});
    ASSERT_TRUE(listener);
    auto addr = *localAddress(listener->get());
    CommunicatorOptions o;
    o.joinTimeout = 1500ms;
    o.log = [](std::string_view) {};
    Communicator r0(o), r1(o);
    ClusterConfig c0, c1;
    c0.size = c1.size = 2;
    c0.rank = 0;
    c1.rank = 1;
    c0.secret = kSecret;
    c1.secret = std::vector<uint8_t>(32, 0x11);
    c0.listenFd = listener->release();
    c1.coordinator = addr;
    Status j0;
    std::thread t0([&] { j0 = r0.join(c0); });
    auto t = Clock::now();
    Status j1 = r1.join(c1);
    t0.join();
    EXPECT_FALSE(j0);
    ASSERT_FALSE(j1);
    EXPECT_NE(j1.message().find("secret"), std::string::npos) << j1.message();
    EXPECT_EQ(j1.code(), ErrorCode::kAuth) << j1.message();
    EXPECT_LT(Clock::now() - t, 5000ms);
}

// Rank 2 of three never starts: rank 0's join times out (kTimeout) and names whom it never
// heard from, by its host-file address, and who did connect.
TEST(Communicator, JoinThatTimesOutNamesTheMissingRanks) {
    SKIP_WITHOUT_IO_URING();
    auto listener = listenOn(HostPort{"127.0.0.1", 0});
    ASSERT_TRUE(listener);
    auto addr = *localAddress(listener->get());
    CommunicatorOptions o;
    o.joinTimeout = 1000ms;
    o.log = [](std::string_view) {};
    Communicator r0(o), r1(o);
    ClusterConfig c0, c1;
    c0.size = c1.size = 3;
    c0.rank = 0;
    c1.rank = 1;
    c0.secret = c1.secret = kSecret;
    c0.listenFd = listener->release();
    c0.hostFile = {addr, HostPort{"127.0.0.1", 1}, HostPort{"127.0.0.1", 9}};
    c1.coordinator = addr;
    Status j1;
    std::thread t1([&] { j1 = r1.join(c1); });
    Status j0 = r0.join(c0);
    t1.join();
    ASSERT_FALSE(j0);
    EXPECT_EQ(j0.code(), ErrorCode::kTimeout) << j0.message();
    EXPECT_NE(j0.message().find("never heard from rank 2 (127.0.0.1:9 in the host file)"),
              std::string::npos)
        << j0.message();
    EXPECT_NE(j0.message().find("; connected: rank 1 at 127.0.0.1:"), std::string::npos)
        << j0.message();
    EXPECT_FALSE(j1);  // it never got the peer table
    EXPECT_NE(j1.code(), ErrorCode::kTimeout) << j1.message();
}

// A rank that dies without a word (its process exits): the others learn it from the closed
// connection, and a request waiting on it fails at once.
TEST(Communicator, VanishedProcessIsDetected) {
    SKIP_WITHOUT_IO_URING();
    auto listener = listenOn(HostPort{"127.0.0.1", 0});
    ASSERT_TRUE(listener);
    auto addr = *localAddress(listener->get());
    pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
        // Rank 1: join, serve echo for a moment, then vanish.
        CommunicatorOptions o;
        o.log = [](std::string_view) {};
        Communicator c(o);
        echoSetup(1, c);
        ClusterConfig cfg;
        cfg.rank = 1;
        cfg.size = 2;
        cfg.secret = kSecret;
        cfg.coordinator = addr;
        if (!c.join(cfg)) ::_exit(1);
        std::this_thread::sleep_for(300ms);
        ::_exit(0);  // no stop(), no Bye
    }
    CommunicatorOptions o;
    o.log = [](std::string_view) {};
    Communicator r0(o);
    echoSetup(0, r0);
    std::atomic<bool> lost{false};
    std::string why;
    std::mutex mu;
    r0.onPeerLost([&](int, std::string_view w) {
        std::lock_guard lk(mu);
        why = std::string(w);
        lost = true;
    });
    ClusterConfig cfg;
    cfg.rank = 0;
    cfg.size = 2;
    cfg.secret = kSecret;
    cfg.listenFd = listener->release();
    ASSERT_TRUE(r0.join(cfg));
    uint64_t x = 1;
    ConstBuffer b(&x, 8);
    RequestOptions ro;
    ro.timeout = 60000ms;
    auto pending = r0.requestAsync(1, kSilent, Buffers(&b, 1), ro);
    ASSERT_TRUE(pending);
    auto t0 = Clock::now();
    auto r = pending->wait();
    EXPECT_LT(Clock::now() - t0, 10000ms);
    ASSERT_FALSE(r);
    int status = 0;
    ::waitpid(child, &status, 0);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
    ASSERT_TRUE(waitUntil([&] { return lost.load(); }));
    std::lock_guard lk(mu);
    EXPECT_NE(why.find("closed by the peer"), std::string::npos) << why;
}

}  // namespace
}  // namespace vmdsm::net
