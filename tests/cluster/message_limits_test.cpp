// The limits of net/message_limits.h that a real Communicator enforces, with forged messages
// between two ranks in one process over loopback: a brick request for more
// than one brick is answered with an error naming the limit, and a macrocell level longer than
// this run's finest level never reaches the handler (the frame is refused and the connection
// closed with the reason). The protocol decoders' limits are tested in cluster_render_core_test.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "cluster/protocol.h"
#include "net/communicator.h"
#include "net/event_loop.h"
#include "net/message_limits.h"
#include "net/socket.h"
#include "vmdsm/net_transport.h"

namespace vmdsm::cluster {
namespace {

using namespace std::chrono_literals;

#define SKIP_WITHOUT_IO_URING()                                              \
    do {                                                                     \
        std::string why = net::ioUringUnavailableReason();                  \
        if (!why.empty()) GTEST_SKIP() << "io_uring unavailable: " << why;  \
    } while (0)

// Two joined ranks; setup(rank, comm) registers types before the join.
struct TwoRanks {
    std::unique_ptr<net::Communicator> comm[2];
    Status start(const std::function<Status(int, net::Communicator&)>& setup) {
        auto listener = net::listenOn(net::HostPort{"127.0.0.1", 0});
        if (!listener) return listener.error();
        auto addr = net::localAddress(listener->get());
        if (!addr) return addr.error();
        for (int r = 0; r < 2; ++r) {
            net::CommunicatorOptions o;
            o.log = [](std::string_view) {};
            comm[r] = std::make_unique<net::Communicator>(o);
            VMDSM_TRY(setup(r, *comm[r]));
        }
        Status st[2];
        const int lfd = listener->release();
        std::thread j1([&] {
            net::ClusterConfig c;
            c.rank = 1;
            c.size = 2;
            c.secret = std::vector<uint8_t>(32, 0x42);
            c.coordinator = *addr;
            st[1] = comm[1]->join(c);
        });
        net::ClusterConfig c;
        c.rank = 0;
        c.size = 2;
        c.secret = std::vector<uint8_t>(32, 0x42);
        c.listenFd = lfd;
        st[0] = comm[0]->join(c);
        j1.join();
        VMDSM_TRY(st[0]);
        return st[1];
    }
    ~TwoRanks() {
        std::thread t([this] {
            if (comm[1]) comm[1]->stop();
        });
        if (comm[0]) comm[0]->stop();
        t.join();
    }
};

TEST(MessageLimits, ABrickRequestForMoreThanOneBrickIsRefusedByName) {
    SKIP_WITHOUT_IO_URING();
    constexpr uint32_t kBrick = 32768;
    std::vector<uint8_t> owned(kBrick * 2, 7);
    std::atomic<int> served{0};
    std::unique_ptr<dsm::NetTransport> t[2];
    TwoRanks c;
    ASSERT_TRUE(c.start([&](int r, net::Communicator& comm) -> Status {
        auto nt = dsm::NetTransport::create(comm, kBrick);
        if (!nt) return nt.error();
        t[r] = std::move(*nt);
        return {};
    }));
    t[0]->setServer([&](uint64_t off, uint64_t n) -> Result<const uint8_t*> {
        ++served;
        if (off + n > owned.size()) return fail("outside");
        return owned.data() + off;
    });
    std::vector<uint8_t> dst(kBrick * 2);
    // A real request for one brick is served.
    ASSERT_TRUE(t[1]->fetch(0, 0, dst.data(), kBrick, 2000ms));
    EXPECT_EQ(served.load(), 1);
    // A forged one for two bricks' bytes: refused before the serve function sees it.
    struct {
        uint64_t offset, bytes;
    } req{0, uint64_t(kBrick) * 2};
    const net::ConstBuffer body = net::asBuffer(req);
    net::CallOptions o;
    o.timeout = 2000ms;
    o.replyInto = dst.data();
    o.replyCapacity = dst.size();
    auto r = c.comm[1]->call(0, dsm::NetTransport::kDefaultTypeBase, net::Buffers(&body, 1), o);
    ASSERT_FALSE(r);
    EXPECT_NE(r.message().find("beyond the limit of one brick"), std::string::npos) << r.message();
    EXPECT_EQ(served.load(), 1);
    // A transport for bricks beyond kMaxBrickRequestBytes is refused at creation.
    net::Communicator spare;
    auto big = dsm::NetTransport::create(spare, uint32_t(net::limits::kMaxBrickRequestBytes + 1));
    ASSERT_FALSE(big);
    EXPECT_NE(big.message().find("kMaxBrickRequestBytes"), std::string::npos) << big.message();
    t[0]->setServer({});
}

TEST(MessageLimits, AMacrocellLevelLongerThanThisRunsIsNeverDelivered) {
    SKIP_WITHOUT_IO_URING();
    RunMessageSizes sizes;
    sizes.levelBytes = 800;
    std::atomic<int> delivered{0};
    std::atomic<bool> lost{false};
    std::mutex mu;
    std::string lostWhy;
    TwoRanks c;
    ASSERT_TRUE(c.start([&](int r, net::Communicator& comm) -> Status {
        Handlers h;
        if (r == 1) h.fullMc = [&](const net::Message& m) {
            EXPECT_LE(m.body.size(), sizes.levelBytes);
            ++delivered;
        };
        if (r == 1)
            comm.onPeerLost([&](int, std::string_view why) {
                std::lock_guard lk(mu);
                lostWhy = std::string(why);
                lost = true;
            });
        return registerTypes(comm, h, sizes);
    }));
    std::vector<std::byte> level(sizes.levelBytes), longer(sizes.levelBytes + 8);
    ASSERT_TRUE(c.comm[0]->send(1, msg::kFullMc, level));
    const auto until = std::chrono::steady_clock::now() + 5s;
    while (delivered.load() == 0 && std::chrono::steady_clock::now() < until)
        std::this_thread::sleep_for(1ms);
    ASSERT_EQ(delivered.load(), 1);
    // Refused by the sender already (the bound is both sides'), or by the receiver.
    if (c.comm[0]->send(1, msg::kFullMc, longer)) {
        while (!lost.load() && std::chrono::steady_clock::now() < until)
            std::this_thread::sleep_for(1ms);
        ASSERT_TRUE(lost.load());
        std::lock_guard lk(mu);
        EXPECT_NE(lostWhy.find("exceeds its bound"), std::string::npos) << lostWhy;
    }
    std::this_thread::sleep_for(20ms);
    EXPECT_EQ(delivered.load(), 1);
}

}  // namespace
}  // namespace vmdsm::cluster
