// The join with strangers at the door: silent connections held open, slowloris
// (a Hello trickled one byte at a time) and a connection flood at rank 0 while the real ranks
// join. Before, the join's acceptor served one handshake at a time with the handshake timeout
// (5 s) each, so each of these kept the real ranks out for 5 s or more per connection; now the
// handshakes run at once (handshake_slots.h) and the real ranks join within their normal time.
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <memory>
#include <thread>

#include "net/auth.h"
#include "net/communicator.h"
#include "net/event_loop.h"
#include "net/handshake_slots.h"
#include "net/socket.h"

namespace vmdsm::net {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

const std::vector<uint8_t> kSecret(32, 0x5a);

// A join of 4 ranks on loopback takes well under 100 ms on a quiet machine; 3 s is generous for
// a loaded 2-core one and still below a single handshake timeout (5 s) of the old serial code.
constexpr auto kJoinBound = 3000ms;

// Rank 0 listens; `attack(addr)` runs before and while ranks 1..3 join; returns how long the
// real join took (from the moment the real ranks start) and rank 0's refused handshakes.
struct AttackedJoin {
    std::chrono::milliseconds took{};
    uint64_t refused = 0;
    std::string error;
};

AttackedJoin joinUnderAttack(const std::function<void(const HostPort&)>& before,
                             const std::function<void(const HostPort&, std::atomic<bool>&)>& during) {
    AttackedJoin out;
    constexpr int kRanks = 4;
    auto listener = listenOn(HostPort{"127.0.0.1", 0});
    if (!listener) {
        out.error = listener.message();
        return out;
    }
    auto addr = *localAddress(listener->get());
    CommunicatorOptions o;
    o.log = [](std::string_view) {};
    o.joinTimeout = 30000ms;  // the default; the old code took 5 s per silent connection
    std::vector<std::unique_ptr<Communicator>> comms;
    for (int r = 0; r < kRanks; ++r) comms.push_back(std::make_unique<Communicator>(o));
    std::vector<Status> st(kRanks);
    std::vector<std::thread> joiners;
    int lfd = listener->release();
    auto join = [&](int r) {
        ClusterConfig c;
        c.rank = r;
        c.size = kRanks;
        c.secret = kSecret;
        if (r == 0)
            c.listenFd = lfd;
        else
            c.coordinator = addr;
        st[size_t(r)] = comms[size_t(r)]->join(c);
    };
    joiners.emplace_back(join, 0);
    if (before) before(addr);
    std::atomic<bool> stop{false};
    std::thread attacker;
    if (during) attacker = std::thread([&] { during(addr, stop); });
    auto t0 = Clock::now();
    for (int r = 1; r < kRanks; ++r) joiners.emplace_back(join, r);
    for (auto& t : joiners) t.join();
    out.took = std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - t0);
    stop = true;
    if (attacker.joinable()) attacker.join();
    for (int r = 0; r < kRanks; ++r)
        if (!st[size_t(r)] && out.error.empty())
            out.error = "rank " + std::to_string(r) + ": " + st[size_t(r)].message();
    if (out.error.empty()) {
        // The cluster works: a barrier across every rank.
        std::vector<std::thread> b;
        std::atomic<int> ok{0};
        for (int r = 0; r < kRanks; ++r)
            b.emplace_back([&, r] { ok += bool(comms[size_t(r)]->barrier(5000ms)); });
        for (auto& t : b) t.join();
        if (ok != kRanks) out.error = "the barrier after the join failed";
    }
    out.refused = comms[0]->stats().authFailures;
    std::vector<std::thread> s;
    for (auto& c : comms) s.emplace_back([&c] { c->stop(); });
    for (auto& t : s) t.join();
    return out;
}

#define SKIP_WITHOUT_IO_URING()                                              \
    do {                                                                     \
        std::string why = ioUringUnavailableReason();                       \
        if (!why.empty()) GTEST_SKIP() << "io_uring unavailable: " << why;  \
    } while (0)

std::vector<Fd> openSilent(const HostPort& addr, int n) {
    std::vector<Fd> held;
    for (int i = 0; i < n; ++i) {
        auto fd = connectTo(addr, Clock::now() + 2s);
        if (fd) held.push_back(std::move(*fd));
    }
    return held;
}

TEST(JoinUnderAttack, HeldSilentConnectionsDoNotKeepTheRealRanksOut) {
    SKIP_WITHOUT_IO_URING();
    std::vector<Fd> held;
    auto r = joinUnderAttack(
        [&](const HostPort& addr) {
            held = openSilent(addr, 8);
            std::this_thread::sleep_for(200ms);  // rank 0 has accepted them all
        },
        nullptr);
    ASSERT_EQ(held.size(), 8u);
    ASSERT_TRUE(r.error.empty()) << r.error;
    EXPECT_LT(r.took, kJoinBound) << "the real ranks waited behind the silent connections";
}

TEST(JoinUnderAttack, SlowlorisDoesNotKeepTheRealRanksOut) {
    SKIP_WITHOUT_IO_URING();
    // Eight connections each trickle a well-formed Hello, one byte every 50 ms (72 bytes: 3.6 s
    // each, under the 5 s handshake deadline so each would have held the old acceptor).
    Hello h;
    h.clusterSize = 4;
    h.fromRank = 1;
    h.toRank = 0;
    h.nonce = randomNonce();
    auto body = encodeHello(h);
    MessageHeader mh;
    mh.type = wire_type::kHello;
    mh.length = uint32_t(body.size());
    std::vector<std::byte> bytes(kHeaderBytes);
    encodeHeader(mh, bytes.data());
    bytes.insert(bytes.end(), body.begin(), body.end());
    std::vector<Fd> held;
    auto r = joinUnderAttack(
        [&](const HostPort& addr) {
            held = openSilent(addr, 8);
            std::this_thread::sleep_for(100ms);
        },
        [&](const HostPort&, std::atomic<bool>& stop) {
            for (size_t i = 0; i < bytes.size() && !stop; ++i) {
                for (auto& fd : held) (void)::send(fd.get(), &bytes[i], 1, MSG_NOSIGNAL);
                std::this_thread::sleep_for(50ms);
            }
        });
    ASSERT_EQ(held.size(), 8u);
    ASSERT_TRUE(r.error.empty()) << r.error;
    EXPECT_LT(r.took, kJoinBound) << "the real ranks waited behind the slowloris";
}

TEST(JoinUnderAttack, AConnectionFloodDoesNotKeepTheRealRanksOut) {
    SKIP_WITHOUT_IO_URING();
    // 64 connections held before the real ranks start (beyond the per-source cap of 16, so the
    // oldest are evicted), then a flood of new ones, some of them with a few bytes, while they
    // join.
    std::vector<Fd> held;
    auto r = joinUnderAttack(
        [&](const HostPort& addr) {
            held = openSilent(addr, 64);
            std::this_thread::sleep_for(200ms);
        },
        [&](const HostPort& addr, std::atomic<bool>& stop) {
            std::vector<Fd> flood;
            for (int i = 0; i < 2000 && !stop; ++i) {
                auto fd = connectTo(addr, Clock::now() + 1s);
                if (!fd) continue;
                if (i % 3 == 0) (void)::send(fd->get(), "\x01\x00", 2, MSG_NOSIGNAL);
                flood.push_back(std::move(*fd));
                if (flood.size() > 300) flood.erase(flood.begin());
                std::this_thread::sleep_for(1ms);
            }
        });
    ASSERT_EQ(held.size(), 64u);
    ASSERT_TRUE(r.error.empty()) << r.error;
    EXPECT_LT(r.took, kJoinBound) << "the real ranks waited behind the flood";
    EXPECT_GE(r.refused, 48u) << "the per-source cap evicted no held connection";
}

// HandshakeSlots on its own: the per-source cap evicts the oldest connection that has not sent a
// Hello, never one whose Hello is in (within the proof grace); at the total cap any source's.
TEST(HandshakeSlots, EvictsTheOldestSilentConnectionOfTheSourceAtItsCap) {
    HandshakeSlots slots({.perSource = 2, .total = 3, .helloBytes = 4,
                          .proofGrace = std::chrono::milliseconds(60000)});
    int a[2], b[2], c[2], d[2];
    for (int* p : {a, b, c, d}) ASSERT_EQ(::socketpair(AF_UNIX, SOCK_STREAM, 0, p), 0);
    auto isShutDown = [](int peer) {
        char x;
        return ::recv(peer, &x, 1, MSG_DONTWAIT) == 0;  // EOF: shut down on our side
    };
    uint64_t ia = slots.admit(a[0], "h1");
    uint64_t ib = slots.admit(b[0], "h1");
    ASSERT_NE(ia, 0u);
    ASSERT_NE(ib, 0u);
    slots.helloReceived(ia);  // a is being challenged: b is the silent one, younger but first
    uint64_t ic = slots.admit(c[0], "h1");
    ASSERT_NE(ic, 0u);
    EXPECT_TRUE(isShutDown(b[1]));
    EXPECT_FALSE(isShutDown(a[1]));
    EXPECT_EQ(slots.evictions(), 1u);
    EXPECT_TRUE(slots.release(ib));
    // c has a whole Hello waiting in its socket: with a challenged too, nothing of h1 may go.
    ASSERT_EQ(::write(c[1], "abcd", 4), 4);
    EXPECT_EQ(slots.admit(d[0], "h1"), 0u);
    // Another source is still admitted, up to the total cap (a, c and this one).
    uint64_t id = slots.admit(d[0], "h2");
    EXPECT_NE(id, 0u);
    EXPECT_EQ(slots.inProgress(), 3u);
    EXPECT_FALSE(slots.release(ia));
    slots.shutdownAll();
    EXPECT_TRUE(isShutDown(d[1]));
    for (int* p : {a, b, c, d}) {
        ::close(p[0]);
        ::close(p[1]);
    }
}

}  // namespace
}  // namespace vmdsm::net
