// Connection's send path on a socketpair(2), with no event loop: the test plays the loop
// (prepareLoopSend, one sendmsg, loopSent) and reads the other end with readFrame, so every
// frame must arrive whole, in order and unmixed, and the queue must stay within its bound.
#include "net/connection.h"

#include <gtest/gtest.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <thread>
#include <vector>

#include "net/socket.h"

namespace vmdsm::net {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

constexpr MessageType kBlob = 16;
constexpr size_t kBig = size_t(1) << 20;  // far more than the socket buffer holds

struct Pair {
    Fd writer, reader;
    TypeTable table;
    SendCounters counters;

    Pair() {
        int sv[2];
        EXPECT_EQ(::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv), 0);
        writer.reset(sv[0]);
        reader.reset(sv[1]);
        int small = 4096;
        ::setsockopt(writer.get(), SOL_SOCKET, SO_SNDBUF, &small, sizeof small);
        table.add(kBlob, "blob", uint32_t(4 * kBig));
    }
    Connection make(size_t queueBytes = size_t(4) << 20) {
        return Connection(0, 1, false, writer.get(), &table, 4096, queueBytes, &counters);
    }
};

std::vector<std::byte> pattern(size_t n, uint8_t seed) {
    std::vector<std::byte> v(n);
    for (size_t i = 0; i < n; ++i) v[i] = std::byte(uint8_t(seed + i * 7 + (i >> 9)));
    return v;
}

Buffers one(const std::vector<std::byte>& v, ConstBuffer& b) {
    b = ConstBuffer(v.data(), v.size());
    return Buffers(&b, 1);
}

MessageHeader blobHeader() {
    MessageHeader h;
    h.type = kBlob;
    return h;
}

// What the event loop does with a connection handed to it: send the queue until it is empty.
void drainAsLoop(Connection& c) {
    for (;;) {
        auto st = c.prepareLoopSend();
        if (st == Connection::LoopSend::kWriterBusy) {
            std::this_thread::sleep_for(1ms);
            continue;
        }
        ASSERT_NE(st, Connection::LoopSend::kClosed);
        if (st == Connection::LoopSend::kEmpty) return;
        pollfd p{c.fd, POLLOUT, 0};
        ASSERT_GE(::poll(&p, 1, 5000), 0);
        ssize_t n = ::sendmsg(c.fd, &c.msg, MSG_DONTWAIT | MSG_NOSIGNAL);
        if (n < 0 && (errno == EAGAIN || errno == EINTR)) continue;
        ASSERT_GT(n, 0) << std::strerror(errno);
        if (!c.loopSent(size_t(n))) return;
    }
}

// Reads `n` frames from the other end on a thread.
struct Reader {
    std::vector<std::vector<std::byte>> bodies;
    std::vector<MessageHeader> headers;
    std::thread t;
    Reader(Pair& p, int n) {
        t = std::thread([this, &p, n] {
            for (int i = 0; i < n; ++i) {
                std::vector<std::byte> body;
                auto h = readFrame(p.reader.get(), p.table, body, Clock::now() + 20s);
                if (!h) {
                    ADD_FAILURE() << "frame " << i << ": " << h.message();
                    return;
                }
                headers.push_back(*h);
                bodies.push_back(std::move(body));
            }
        });
    }
    void join() { t.join(); }
};

TEST(Connection, WritesAWholeFrameStraightFromTheCallersPieces) {
    Pair p;
    Connection c = p.make();
    auto a = pattern(10, 1), b = pattern(0, 2), d = pattern(300, 3);
    ConstBuffer pieces[] = {ConstBuffer(a.data(), a.size()), ConstBuffer(b.data(), b.size()),
                            ConstBuffer(d.data(), d.size())};
    MessageHeader h = blobHeader();
    h.requestId = 77;
    auto r = c.send(h, Buffers(pieces, 3), Clock::now() + 1s, false);
    ASSERT_TRUE(r.status) << r.status.message();
    EXPECT_FALSE(r.handOff);
    EXPECT_TRUE(c.queueEmpty());
    std::vector<std::byte> body;
    auto got = readFrame(p.reader.get(), p.table, body, Clock::now() + 1s);
    ASSERT_TRUE(got) << got.message();
    EXPECT_EQ(got->length, 310u);
    EXPECT_EQ(got->requestId, 77u);
    std::vector<std::byte> want = a;
    want.insert(want.end(), d.begin(), d.end());
    EXPECT_EQ(body, want);
    EXPECT_EQ(p.counters.bytesQueued.load(), 0u);
}

TEST(Connection, ClosedConnectionRefusesSendsWithItsReason) {
    Pair p;
    Connection c = p.make();
    EXPECT_FALSE(c.closed());
    EXPECT_TRUE(c.markClosed("the peer left"));
    EXPECT_FALSE(c.markClosed("again"));
    EXPECT_TRUE(c.closed());
    EXPECT_EQ(c.closeReason(), "the peer left");
    auto r = c.send(blobHeader(), {}, Clock::now() + 1s, false);
    ASSERT_FALSE(r.status);
    EXPECT_EQ(r.status.message(), "rank 1: connection closed (the peer left)");
    EXPECT_FALSE(r.handOff);
    EXPECT_EQ(c.prepareLoopSend(), Connection::LoopSend::kClosed);
}

TEST(Connection, LoopThreadNeverWaitsAndOthersQueueBehindIt) {
    Pair p;
    Connection c = p.make();
    auto big = pattern(kBig, 5), small = pattern(100, 6);
    ConstBuffer b1, b2;
    // The loop thread: what the full socket does not take is queued and handed to the loop.
    auto t = Clock::now();
    auto r = c.send(blobHeader(), one(big, b1), Clock::now() + 10s, true);
    EXPECT_LT(Clock::now() - t, 2s);
    ASSERT_TRUE(r.status) << r.status.message();
    EXPECT_TRUE(r.handOff);
    EXPECT_FALSE(c.queueEmpty());
    // Another thread finds the loop owning the socket: its frame is copied behind.
    auto r2 = c.send(blobHeader(), one(small, b2), Clock::now() + 10s, false);
    ASSERT_TRUE(r2.status);
    EXPECT_FALSE(r2.handOff);
    EXPECT_GT(p.counters.bytesQueued.load(), small.size());
    Reader reader(p, 2);
    drainAsLoop(c);
    reader.join();
    ASSERT_EQ(reader.bodies.size(), 2u);
    EXPECT_EQ(reader.bodies[0], big);
    EXPECT_EQ(reader.bodies[1], small);
    EXPECT_TRUE(c.queueEmpty());
    // The loop gave the socket back: the next send is written directly again.
    auto r3 = c.send(blobHeader(), one(small, b2), Clock::now() + 1s, false);
    EXPECT_TRUE(r3.status);
    EXPECT_FALSE(r3.handOff);
}

TEST(Connection, QueueIsBoundedAndAFullQueueFailsAfterTheTimeout) {
    Pair p;
    Connection c = p.make(64 << 10);
    auto big = pattern(kBig, 7), mid = pattern(40 << 10, 8);
    ConstBuffer b;
    ASSERT_TRUE(c.send(blobHeader(), one(big, b), Clock::now() + 1s, true).status);
    // The rest of the big frame already exceeds the bound; one more frame no longer fits.
    auto t = Clock::now();
    auto r = c.send(blobHeader(), one(mid, b), Clock::now() + 100ms, false);
    EXPECT_GE(Clock::now() - t, 90ms);
    ASSERT_FALSE(r.status);
    EXPECT_NE(r.status.message().find("send queue full"), std::string::npos) << r.status.message();
    EXPECT_EQ(p.counters.queueWaits.load(), 1u);
    // On the loop thread a full queue fails at once.
    t = Clock::now();
    auto r2 = c.send(blobHeader(), one(mid, b), Clock::now() + 10s, true);
    EXPECT_LT(Clock::now() - t, 1s);
    EXPECT_FALSE(r2.status);
    Reader reader(p, 1);
    drainAsLoop(c);
    reader.join();
    ASSERT_EQ(reader.bodies.size(), 1u);
    EXPECT_EQ(reader.bodies[0], big);  // nothing of the refused frames reached the wire
}

TEST(Connection, BlockedWriterKeepsTheSocketAndQueuesTheRestAtItsDeadline) {
    Pair p;
    Connection c = p.make();
    auto big = pattern(kBig, 9), other = pattern(1000, 10);
    ConstBuffer b1, b2;
    // Nobody reads: the calling thread writes what fits, polls until its deadline, then queues
    // the rest of its frame (never a cut frame) and returns OK.
    std::thread second;
    Connection::SendResult r2;
    auto r = [&] {
        // While it waits, a second thread's frame must go behind the whole first frame.
        second = std::thread([&] {
            std::this_thread::sleep_for(50ms);
            r2 = c.send(blobHeader(), one(other, b2), Clock::now() + 5s, false);
        });
        return c.send(blobHeader(), one(big, b1), Clock::now() + 300ms, false);
    }();
    second.join();
    ASSERT_TRUE(r.status) << r.status.message();
    EXPECT_TRUE(r.handOff);
    ASSERT_TRUE(r2.status) << r2.status.message();
    EXPECT_EQ(p.counters.sendsBlocked.load(), 1u);
    Reader reader(p, 2);
    drainAsLoop(c);
    reader.join();
    ASSERT_EQ(reader.bodies.size(), 2u);
    EXPECT_EQ(reader.bodies[0], big);
    EXPECT_EQ(reader.bodies[1], other);
}

TEST(Connection, BlockedWriterFinishesWhenTheReaderCatchesUp) {
    Pair p;
    Connection c = p.make();
    auto big = pattern(kBig, 11);
    ConstBuffer b;
    Reader reader(p, 1);
    auto r = c.send(blobHeader(), one(big, b), Clock::now() + 20s, false);
    reader.join();
    ASSERT_TRUE(r.status) << r.status.message();
    EXPECT_FALSE(r.handOff);  // written whole from the caller's buffer, nothing queued
    EXPECT_EQ(p.counters.bytesQueued.load(), 0u);
    ASSERT_EQ(reader.bodies.size(), 1u);
    EXPECT_EQ(reader.bodies[0], big);
}

}  // namespace
}  // namespace vmdsm::net
