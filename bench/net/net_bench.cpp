// net_bench: the message layer beside plain blocking TCP, measured in the same run
// (docs/net.md). Per run the driver forks a server process; client (parent) and server (child)
// are pinned according to the placement, then measure in turn:
//
//   raw TCP (blocking sockets, TCP_NODELAY, one send()/recv() pair per message):
//     rtt16      16-byte message, 16-byte answer
//     req32k     16-byte request, 32 KiB answer
//     stream32k  one-way 32 KiB messages, then a 1-byte acknowledgement
//   Communicator (src/net):
//     chain16    16-byte one-way messages bounced handler to handler (the loop threads only;
//                the paper's "per task round trip")
//     call16     call() of 16 bytes with a 16-byte reply: loop path and direct channel
//     req32k     call() of 16 bytes with a 32 KiB reply received into the caller's buffer
//     stream32k  send() of 32 KiB messages from one thread, then a request the server answers
//                once it has handled them all
//
// Latencies are the median over runs of each run's median; bandwidths the median over runs.
// Placements: same (both processes on CPU 0), cross (client CPU 0, server CPU 1), free
// (no pinning). Inside each process every thread inherits the process's placement.
//
// Usage: net_bench [--runs R] [--iters N] [--stream-mb M] [--placement same,cross,free]
//                  [--wait-spin-us U] [--loop-spin-us U] [--staging BYTES]
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sched.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <future>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "net/communicator.h"
#include "net/socket.h"

using namespace vmdsm;
using namespace vmdsm::net;
using Clock = std::chrono::steady_clock;

namespace {

struct Options {
    int runs = 5;
    int iters = 2000;
    int streamMb = 64;
    std::vector<std::string> placements = {"same", "cross", "free"};
    int waitSpinUs = 0;
    int loopSpinUs = 0;
    int stagingBytes = 0;  // 0: the Communicator's default
};

constexpr size_t kBig = 32768;
constexpr MessageType kChainPing = 16, kChainPong = 17, kCall = 18, kCallReply = 19, kBulk = 20,
                      kBulkReply = 21, kStream = 22, kStreamDone = 23, kStreamDoneReply = 24;

void pin(const std::string& placement, bool server) {
    if (placement == "free") {
        cpu_set_t all;
        CPU_ZERO(&all);
        for (int c = 0; c < CPU_SETSIZE && c < int(std::thread::hardware_concurrency()); ++c)
            CPU_SET(c, &all);
        sched_setaffinity(0, sizeof all, &all);
        return;
    }
    cpu_set_t s;
    CPU_ZERO(&s);
    CPU_SET(placement == "cross" && server ? 1 : 0, &s);
    if (sched_setaffinity(0, sizeof s, &s) != 0) std::perror("sched_setaffinity");
}

void die(const std::string& what) {
    std::fprintf(stderr, "net_bench: %s\n", what.c_str());
    std::_Exit(2);
}

void must(const Status& s) {
    if (!s) die(s.message());
}

void readAll(int fd, void* p, size_t n) {
    auto* c = static_cast<char*>(p);
    while (n) {
        ssize_t r = ::recv(fd, c, n, 0);
        if (r <= 0) die("raw recv failed");
        c += r;
        n -= size_t(r);
    }
}

void writeAllRaw(int fd, const void* p, size_t n) {
    auto* c = static_cast<const char*>(p);
    while (n) {
        ssize_t r = ::send(fd, c, n, MSG_NOSIGNAL);
        if (r <= 0) die("raw send failed");
        c += r;
        n -= size_t(r);
    }
}

double medianOf(std::vector<double> v) {
    if (v.empty()) return 0;
    std::sort(v.begin(), v.end());
    size_t n = v.size();
    return n % 2 ? v[n / 2] : (v[n / 2 - 1] + v[n / 2]) / 2;
}

double usSince(Clock::time_point t) {
    return std::chrono::duration<double, std::micro>(Clock::now() - t).count();
}

// ---- raw TCP ----

void rawServer(int listenFd) {
    auto fd = acceptBefore(listenFd, Clock::now() + std::chrono::seconds(30));
    if (!fd) die(fd.message());
    int one = 1;
    ::setsockopt(fd->get(), IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    std::vector<char> big(kBig, 'x');
    for (;;) {
        char cmd[16];
        readAll(fd->get(), cmd, 16);
        if (cmd[0] == 1) {
            writeAllRaw(fd->get(), cmd, 16);
        } else if (cmd[0] == 2) {
            writeAllRaw(fd->get(), big.data(), big.size());
        } else if (cmd[0] == 3) {
            uint64_t n = 0;
            std::memcpy(&n, cmd + 8, 8);
            for (uint64_t i = 0; i < n; ++i) readAll(fd->get(), big.data(), big.size());
            char ack = 1;
            writeAllRaw(fd->get(), &ack, 1);
        } else {
            return;
        }
    }
}

struct RawResult {
    double rtt16 = 0, req32k = 0, streamMbit = 0;
};

RawResult rawClient(const HostPort& addr, const Options& o) {
    auto fd = connectTo(addr, Clock::now() + std::chrono::seconds(30));
    if (!fd) die(fd.message());
    int one = 1;
    ::setsockopt(fd->get(), IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    RawResult r;
    char cmd[16] = {};
    std::vector<double> lat;
    cmd[0] = 1;
    for (int i = 0; i < o.iters; ++i) {
        auto t = Clock::now();
        writeAllRaw(fd->get(), cmd, 16);
        readAll(fd->get(), cmd, 16);
        lat.push_back(usSince(t));
    }
    r.rtt16 = medianOf(lat);
    lat.clear();
    std::vector<char> big(kBig);
    cmd[0] = 2;
    for (int i = 0; i < o.iters; ++i) {
        auto t = Clock::now();
        writeAllRaw(fd->get(), cmd, 16);
        readAll(fd->get(), big.data(), big.size());
        lat.push_back(usSince(t));
    }
    r.req32k = medianOf(lat);
    uint64_t n = uint64_t(o.streamMb) * (1 << 20) / kBig;
    cmd[0] = 3;
    std::memcpy(cmd + 8, &n, 8);
    auto t = Clock::now();
    writeAllRaw(fd->get(), cmd, 16);
    for (uint64_t i = 0; i < n; ++i) writeAllRaw(fd->get(), big.data(), big.size());
    char ack;
    readAll(fd->get(), &ack, 1);
    r.streamMbit = double(n * kBig) * 8 / usSince(t);
    cmd[0] = 4;
    writeAllRaw(fd->get(), cmd, 16);
    return r;
}

// ---- Communicator ----

CommunicatorOptions commOptions(const Options& o) {
    CommunicatorOptions c;
    c.channelsPerPeer = 1;
    c.waitSpin = std::chrono::microseconds(o.waitSpinUs);
    c.loopSpin = std::chrono::microseconds(o.loopSpinUs);
    if (o.stagingBytes > 0) c.recvStagingBytes = size_t(o.stagingBytes);
    return c;
}

const std::vector<uint8_t> kSecret(32, 0x42);

void commServer(const HostPort& coordinator, const Options& o) {
    Communicator comm(commOptions(o));
    std::vector<uint8_t> big(kBig, 'y');
    std::atomic<uint64_t> streamed{0};
    std::mutex mu;
    std::optional<ReplyAddress> doneAsk;
    uint64_t doneWant = 0;
    must(comm.registerType(kChainPing, "chain-ping", 16, [&](const Message& m) {
        ConstBuffer b(m.body);
        (void)comm.send(m.peer, kChainPong, Buffers(&b, 1));
    }));
    must(comm.registerType(kChainPong, "chain-pong", 16));
    must(comm.registerType(kCall, "call", 16, [&](const Message& m) {
        ConstBuffer b(m.body);
        (void)comm.reply(m, kCallReply, Buffers(&b, 1));
    }));
    must(comm.registerType(kCallReply, "call-reply", 16));
    must(comm.registerType(kBulk, "bulk", 16, [&](const Message& m) {
        ConstBuffer b(big.data(), big.size());
        (void)comm.reply(m, kBulkReply, Buffers(&b, 1));
    }));
    must(comm.registerType(kBulkReply, "bulk-reply", uint32_t(kBig)));
    auto answerDone = [&] {
        if (doneAsk && streamed.load() >= doneWant) {
            (void)comm.reply(*doneAsk, kStreamDoneReply, {});
            doneAsk.reset();
        }
    };
    must(comm.registerType(kStream, "stream", uint32_t(kBig), [&](const Message&) {
        ++streamed;
        std::lock_guard lk(mu);
        answerDone();
    }));
    must(comm.registerType(kStreamDone, "stream-done", 8, [&](const Message& m) {
        std::lock_guard lk(mu);
        std::memcpy(&doneWant, m.body.data(), 8);
        doneAsk = m.from;
        answerDone();
    }));
    must(comm.registerType(kStreamDoneReply, "stream-done-reply", 0));
    ClusterConfig c;
    c.rank = 1;
    c.size = 2;
    c.secret = kSecret;
    c.coordinator = coordinator;
    must(comm.join(c));
    must(comm.barrier(std::chrono::seconds(300)));  // the client is done
    comm.stop();
}

struct CommResult {
    double chain16 = 0, callLoop16 = 0, callDirect16 = 0, req32kLoop = 0, req32kDirect = 0,
           streamMbit = 0;
};

CommResult commClient(int listenFd, const Options& o) {
    Communicator comm(commOptions(o));
    std::mutex mu;
    std::condition_variable cv;
    int chainLeft = 0;
    std::vector<double> chainLat;
    Clock::time_point chainSent;
    must(comm.registerType(kChainPing, "chain-ping", 16));
    must(comm.registerType(kChainPong, "chain-pong", 16, [&](const Message& m) {
        std::lock_guard lk(mu);
        chainLat.push_back(usSince(chainSent));
        if (--chainLeft > 0) {
            ConstBuffer b(m.body);
            chainSent = Clock::now();
            (void)comm.send(m.peer, kChainPing, Buffers(&b, 1));
        } else {
            cv.notify_all();
        }
    }));
    must(comm.registerType(kCall, "call", 16));
    must(comm.registerType(kCallReply, "call-reply", 16));
    must(comm.registerType(kBulk, "bulk", 16));
    must(comm.registerType(kBulkReply, "bulk-reply", uint32_t(kBig)));
    must(comm.registerType(kStream, "stream", uint32_t(kBig)));
    must(comm.registerType(kStreamDone, "stream-done", 8));
    must(comm.registerType(kStreamDoneReply, "stream-done-reply", 0));
    ClusterConfig c;
    c.rank = 0;
    c.size = 2;
    c.secret = kSecret;
    c.listenFd = listenFd;
    must(comm.join(c));
    CommResult r;
    uint64_t payload[2] = {1, 2};
    ConstBuffer pb(payload, 16);
    {
        {
            std::unique_lock lk(mu);
            chainLeft = o.iters;
            chainSent = Clock::now();
            must(comm.send(1, kChainPing, Buffers(&pb, 1)));
        }
        std::unique_lock lk(mu);
        cv.wait(lk, [&] { return chainLeft <= 0; });
        r.chain16 = medianOf(chainLat);
    }
    auto timeCalls = [&](MessageType type, CallPath path, void* into, size_t cap) {
        CallOptions co;
        co.path = path;
        co.replyInto = into;
        co.replyCapacity = cap;
        std::vector<double> lat;
        lat.reserve(size_t(o.iters));
        for (int i = 0; i < o.iters; ++i) {
            auto t = Clock::now();
            auto rep = comm.call(1, type, Buffers(&pb, 1), co);
            lat.push_back(usSince(t));
            if (!rep) die(rep.message());
        }
        return medianOf(lat);
    };
    std::vector<uint8_t> dst(kBig);
    r.callLoop16 = timeCalls(kCall, CallPath::kLoop, nullptr, 0);
    r.callDirect16 = timeCalls(kCall, CallPath::kDirect, nullptr, 0);
    r.req32kLoop = timeCalls(kBulk, CallPath::kLoop, dst.data(), dst.size());
    r.req32kDirect = timeCalls(kBulk, CallPath::kDirect, dst.data(), dst.size());
    {
        uint64_t n = uint64_t(o.streamMb) * (1 << 20) / kBig;
        std::vector<uint8_t> big(kBig, 'z');
        ConstBuffer bb(big.data(), big.size());
        auto t = Clock::now();
        for (uint64_t i = 0; i < n; ++i) must(comm.send(1, kStream, Buffers(&bb, 1)));
        ConstBuffer nb(&n, 8);
        CallOptions co;
        co.path = CallPath::kLoop;
        co.timeout = std::chrono::seconds(120);
        auto rep = comm.call(1, kStreamDone, Buffers(&nb, 1), co);
        if (!rep) die(rep.message());
        r.streamMbit = double(n * kBig) * 8 / usSince(t);
        if (std::getenv("NET_BENCH_DEBUG")) {
            auto st = comm.stats();
            std::fprintf(stderr, "stream: %llu bytes queued, %llu queue waits, %llu blocked sends\n",
                         (unsigned long long)st.bytesQueued, (unsigned long long)st.sendQueueFullWaits,
                         (unsigned long long)st.sendsBlocked);
        }
    }
    must(comm.barrier(std::chrono::seconds(60)));
    comm.stop();
    return r;
}

struct RunResult {
    RawResult raw;
    CommResult comm;
};

RunResult oneRun(const std::string& placement, const Options& o) {
    auto rawL = listenOn(HostPort{"127.0.0.1", 0});
    auto commL = listenOn(HostPort{"127.0.0.1", 0});
    if (!rawL || !commL) die("listen failed");
    HostPort rawAddr = *localAddress(rawL->get());
    HostPort commAddr = *localAddress(commL->get());
    std::fflush(stdout);
    pid_t child = ::fork();
    if (child < 0) die("fork failed");
    if (child == 0) {
        pin(placement, true);
        commL->reset();
        rawServer(rawL->get());
        rawL->reset();
        commServer(commAddr, o);
        std::_Exit(0);
    }
    pin(placement, false);
    rawL->reset();
    RunResult r;
    r.raw = rawClient(rawAddr, o);
    r.comm = commClient(commL->release(), o);
    int st = 0;
    ::waitpid(child, &st, 0);
    if (!WIFEXITED(st) || WEXITSTATUS(st) != 0) die("server process failed");
    pin("free", false);
    return r;
}

std::vector<std::string> split(const std::string& s) {
    std::vector<std::string> out;
    size_t start = 0;
    while (start <= s.size()) {
        size_t end = s.find(',', start);
        if (end == std::string::npos) end = s.size();
        if (end > start) out.push_back(s.substr(start, end - start));
        start = end + 1;
    }
    return out;
}

}  // namespace

int main(int argc, char** argv) {
    Options o;
    for (int i = 1; i < argc; ++i) {
        std::string a = argv[i];
        auto next = [&]() -> std::string {
            if (i + 1 >= argc) die("missing value for " + a);
            return argv[++i];
        };
        if (a == "--runs") o.runs = std::stoi(next());
        else if (a == "--iters") o.iters = std::stoi(next());
        else if (a == "--stream-mb") o.streamMb = std::stoi(next());
        else if (a == "--placement") o.placements = split(next());
        else if (a == "--wait-spin-us") o.waitSpinUs = std::stoi(next());
        else if (a == "--loop-spin-us") o.loopSpinUs = std::stoi(next());
        else if (a == "--staging") o.stagingBytes = std::stoi(next());
        else {
            std::fprintf(stderr,
                         "usage: net_bench [--runs R] [--iters N] [--stream-mb M] [--placement "
                         "same,cross,free] [--wait-spin-us U] [--loop-spin-us U] [--staging BYTES]\n");
            return a == "--help" ? 0 : 2;
        }
    }
    if (std::thread::hardware_concurrency() < 2)
        o.placements.erase(std::remove(o.placements.begin(), o.placements.end(), "cross"),
                           o.placements.end());
    std::printf("net_bench: %d runs x %d iterations, stream %d MiB, wait spin %d us, loop spin %d "
                "us, staging %d bytes\n",
                o.runs, o.iters, o.streamMb, o.waitSpinUs, o.loopSpinUs,
                o.stagingBytes ? o.stagingBytes : int(CommunicatorOptions{}.recvStagingBytes));
    std::printf("%-6s %-34s %10s %10s %10s\n", "place", "measure", "raw TCP", "net loop",
                "net direct");
    for (const auto& placement : o.placements) {
        std::vector<RunResult> runs;
        for (int k = 0; k < o.runs; ++k) runs.push_back(oneRun(placement, o));
        auto med = [&](auto get) {
            std::vector<double> v;
            for (const auto& r : runs) v.push_back(get(r));
            return medianOf(v);
        };
        std::printf("%-6s %-34s %10.1f %10.1f %10s\n", placement.c_str(),
                    "16 B round trip (us)", med([](auto& r) { return r.raw.rtt16; }),
                    med([](auto& r) { return r.comm.chain16; }), "-");
        std::printf("%-6s %-34s %10s %10.1f %10.1f\n", placement.c_str(),
                    "16 B call() round trip (us)", "-",
                    med([](auto& r) { return r.comm.callLoop16; }),
                    med([](auto& r) { return r.comm.callDirect16; }));
        std::printf("%-6s %-34s %10.1f %10.1f %10.1f\n", placement.c_str(),
                    "16 B request, 32 KiB reply (us)", med([](auto& r) { return r.raw.req32k; }),
                    med([](auto& r) { return r.comm.req32kLoop; }),
                    med([](auto& r) { return r.comm.req32kDirect; }));
        std::printf("%-6s %-34s %10.0f %10.0f %10s\n", placement.c_str(),
                    "32 KiB stream (Mbit/s)", med([](auto& r) { return r.raw.streamMbit; }),
                    med([](auto& r) { return r.comm.streamMbit; }), "-");
        std::fflush(stdout);
    }
    return 0;
}
