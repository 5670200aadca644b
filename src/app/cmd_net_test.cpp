// `vmdsm net-test`: a diagnostic that joins the cluster, exchanges every kind of message with
// every peer and checks each byte, then prints the layer's statistics (net/stats.h). Used by
// tests/net/ under `vmdsm launch`, mpirun and host files; handy to check a real cluster's
// set-up. Exit status 0 only if every check passed.
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <thread>
#include <vector>

#include "app/cluster_bootstrap.h"
#include "app/commands.h"
#include "app/net_options.h"
#include "net/communicator.h"

namespace vmdsm::app {

namespace {

using namespace std::chrono_literals;

constexpr net::MessageType kPing = 16, kPong = 17, kBulkRequest = 18, kBulkReply = 19,
                           kStream = 20, kStreamDone = 21;
constexpr size_t kBulkBytes = 32768;
constexpr size_t kStreamBytes = 32768;

struct NetTestOptions {
    net::BootstrapOptions cluster;
    int rounds = 100;
    int stream = 64;
    int channels = 1;
    int failRank = -1;
    int lingerMs = 0;
    int timeoutMs = 20000;
    bool stats = true;
};

uint8_t pattern(uint64_t seed, size_t i) { return uint8_t(seed * 131 + i * 7 + (i >> 8)); }

struct PeerState {
    uint64_t nextSeq = 0;
    uint64_t badStream = 0;
    int64_t doneCount = -1;  // announced by the peer's stream-done
};

int runNetTest(const NetTestOptions& o) {
    auto cfg = app::resolveCluster(o.cluster);
    if (!cfg) {
        std::fprintf(stderr, "net-test: error: %s\n", cfg.message().c_str());
        return 1;
    }
    net::CommunicatorOptions copt;
    copt.channelsPerPeer = o.channels;
    copt.joinTimeout = std::chrono::milliseconds(o.timeoutMs);
    net::Communicator comm(copt);

    std::mutex mu;
    std::condition_variable cv;
    std::vector<PeerState> peers(size_t(cfg->size));

    auto must = [](Status s) {
        if (!s) {
            std::fprintf(stderr, "net-test: error: %s\n", s.message().c_str());
            std::exit(1);
        }
    };
    must(comm.registerType(kPing, "ping", 64, [&comm](const net::Message& m) {
        net::ConstBuffer b(m.body);
        (void)comm.reply(m, kPong, net::Buffers(&b, 1));
    }));
    must(comm.registerType(kPong, "pong", 64));
    must(comm.registerType(kBulkRequest, "bulk-request", 16, [&comm](const net::Message& m) {
        uint64_t seed = 0;
        if (m.body.size() == 8) std::memcpy(&seed, m.body.data(), 8);
        std::vector<uint8_t> data(kBulkBytes);
        for (size_t i = 0; i < data.size(); ++i) data[i] = pattern(seed, i);
        net::ConstBuffer b(data.data(), data.size());
        (void)comm.reply(m, kBulkReply, net::Buffers(&b, 1));
    }));
    must(comm.registerType(kBulkReply, "bulk-reply", uint32_t(kBulkBytes)));
    must(comm.registerType(kStream, "stream", uint32_t(kStreamBytes), [&](const net::Message& m) {
        std::lock_guard lk(mu);
        PeerState& ps = peers[size_t(m.peer)];
        uint64_t seq = ~0ull;
        if (m.body.size() == kStreamBytes) std::memcpy(&seq, m.body.data(), 8);
        bool ok = seq == ps.nextSeq;
        for (size_t i = 8; ok && i < m.body.size(); ++i)
            ok = uint8_t(m.body[i]) == pattern(seq + uint64_t(m.peer), i);
        if (!ok) ++ps.badStream;
        ++ps.nextSeq;
    }));
    must(comm.registerType(kStreamDone, "stream-done", 8, [&](const net::Message& m) {
        std::lock_guard lk(mu);
        int64_t n = -2;
        if (m.body.size() == 8) std::memcpy(&n, m.body.data(), 8);
        peers[size_t(m.peer)].doneCount = n;
        cv.notify_all();
    }));
    comm.onPeerLost([](int peer, std::string_view why) {
        if (why.starts_with("left")) return;  // it finished and said goodbye
        std::fprintf(stderr, "net-test: rank %d is gone: %.*s\n", peer, int(why.size()), why.data());
    });
    if (Status s = comm.join(*cfg); !s) {
        std::fprintf(stderr, "net-test: join failed: %s\n", s.message().c_str());
        return 1;
    }
    const int rank = comm.rank(), size = comm.size();
    std::printf("net-test: rank %d of %d joined (%s), pid %d\n", rank, size, cfg->source.c_str(),
                int(::getpid()));
    std::fflush(stdout);
    if (rank == o.failRank) {
        std::fprintf(stderr, "net-test: rank %d failing on purpose (--fail-rank)\n", rank);
        return 3;
    }

    int failures = 0;
    auto check = [&](bool ok, const char* what, int peer, const std::string& detail = {}) {
        if (ok) return;
        ++failures;
        std::fprintf(stderr, "net-test: rank %d: %s with rank %d failed%s%s\n", rank, what, peer,
                     detail.empty() ? "" : ": ", detail.c_str());
    };
    net::CallOptions loopPath;
    loopPath.path = net::CallPath::kLoop;
    loopPath.timeout = std::chrono::milliseconds(o.timeoutMs);
    net::CallOptions directPath = loopPath;
    directPath.path = net::CallPath::kDirect;

    for (int p = 0; p < size; ++p) {
        if (p == rank) continue;
        for (const auto* path : {&loopPath, &directPath}) {
            if (path == &directPath && o.channels == 0) continue;
            const char* name = path == &loopPath ? "ping (loop path)" : "ping (direct channel)";
            for (int i = 0; i < o.rounds; ++i) {
                uint64_t body[2] = {uint64_t(rank) << 32 | uint64_t(p), uint64_t(i)};
                net::ConstBuffer b(body, sizeof body);
                auto r = comm.call(p, kPing, net::Buffers(&b, 1), *path);
                if (!r) {
                    check(false, name, p, r.message());
                    break;
                }
                check(r->type == kPong && r->size == sizeof body &&
                          std::memcmp(r->body.data(), body, sizeof body) == 0,
                      name, p, "echo differs");
            }
        }
        // 32 KB replies received straight into our buffer, on both paths, and several at once.
        std::vector<uint8_t> buf(kBulkBytes);
        for (int i = 0; i < 8; ++i) {
            uint64_t seed = uint64_t(rank * 1000 + p * 10 + i);
            net::ConstBuffer b(&seed, 8);
            net::CallOptions co = i % 2 ? directPath : loopPath;
            if (o.channels == 0) co = loopPath;
            co.replyInto = buf.data();
            co.replyCapacity = buf.size();
            std::memset(buf.data(), 0, buf.size());
            auto r = comm.call(p, kBulkRequest, net::Buffers(&b, 1), co);
            if (!r) {
                check(false, "32 KB reply", p, r.message());
                continue;
            }
            bool ok = r->size == kBulkBytes && r->body.empty();
            for (size_t k = 0; ok && k < buf.size(); ++k) ok = buf[k] == pattern(seed, k);
            check(ok, "32 KB reply", p, "bytes differ");
        }
        {
            std::vector<std::vector<uint8_t>> bufs(8, std::vector<uint8_t>(kBulkBytes));
            std::vector<net::PendingReply> waits;
            for (int i = 0; i < 8; ++i) {
                uint64_t seed = uint64_t(rank * 1000 + p * 10 + i + 100);
                net::ConstBuffer b(&seed, 8);
                net::RequestOptions ro;
                ro.timeout = std::chrono::milliseconds(o.timeoutMs);
                ro.replyInto = bufs[size_t(i)].data();
                ro.replyCapacity = kBulkBytes;
                auto h = comm.requestAsync(p, kBulkRequest, net::Buffers(&b, 1), ro);
                if (!h) {
                    check(false, "asynchronous 32 KB request", p, h.message());
                    continue;
                }
                waits.push_back(std::move(*h));
            }
            for (size_t i = 0; i < waits.size(); ++i) {
                auto r = waits[i].wait();
                uint64_t seed = uint64_t(rank * 1000 + p * 10 + int(i) + 100);
                bool ok = r && r->size == kBulkBytes;
                for (size_t k = 0; ok && k < kBulkBytes; ++k) ok = bufs[i][k] == pattern(seed, k);
                check(ok, "asynchronous 32 KB request", p, r ? "bytes differ" : r.message());
            }
        }
        // A stream of 32 KB one-way messages, sent as two gather pieces each.
        std::vector<uint8_t> msg(kStreamBytes);
        int64_t sent = 0;
        for (int i = 0; i < o.stream; ++i) {
            uint64_t seq = uint64_t(i);
            for (size_t k = 8; k < msg.size(); ++k) msg[k] = pattern(seq + uint64_t(rank), k);
            net::ConstBuffer pieces[2] = {net::ConstBuffer(&seq, 8),
                                          net::ConstBuffer(msg.data() + 8, msg.size() - 8)};
            Status s = comm.send(p, kStream, net::Buffers(pieces, 2));
            if (!s) {
                check(false, "stream", p, s.message());
                break;
            }
            ++sent;
        }
        net::ConstBuffer done(&sent, 8);
        check(bool(comm.send(p, kStreamDone, net::Buffers(&done, 1))), "stream-done", p);
    }
    {
        std::unique_lock lk(mu);
        bool all = cv.wait_for(lk, std::chrono::milliseconds(o.timeoutMs), [&] {
            for (int p = 0; p < size; ++p)
                if (p != rank && peers[size_t(p)].doneCount < 0) return false;
            return true;
        });
        for (int p = 0; p < size; ++p) {
            if (p == rank) continue;
            const PeerState& ps = peers[size_t(p)];
            check(all && ps.doneCount == int64_t(ps.nextSeq) && ps.badStream == 0,
                  "receiving the stream", p,
                  std::to_string(ps.nextSeq) + " messages, " + std::to_string(ps.badStream) +
                      " bad, peer announced " + std::to_string(ps.doneCount));
        }
    }
    if (Status s = comm.barrier(std::chrono::milliseconds(o.timeoutMs)); !s)
        check(false, "barrier", 0, s.message());
    net::NetStats st = comm.stats();
    if (o.stats) std::printf("%s", st.format().c_str());
    auto t = st.totalSent();
    std::printf("net-test: rank %d %s: %d peers, %llu messages and %llu bytes sent\n", rank,
                failures ? "FAILED" : "OK", size - 1, (unsigned long long)t.messages,
                (unsigned long long)t.bytes);
    std::fflush(stdout);
    if (o.lingerMs > 0) std::this_thread::sleep_for(std::chrono::milliseconds(o.lingerMs));
    // Nobody may leave before everybody is done with everybody.
    if (Status s = comm.barrier(std::chrono::milliseconds(o.timeoutMs)); !s)
        check(false, "final barrier", 0, s.message());
    comm.stop();
    return failures ? 1 : 0;
}

}  // namespace

void addNetTestCommand(CLI::App& app, int& exitCode) {
    auto* cmd = app.add_subcommand(
        "net-test",
        "Diagnostic: join the cluster, exchange requests, 32 KB replies and streams with every "
        "peer, verify them and print message statistics");
    auto o = std::make_shared<NetTestOptions>();
    addClusterOptions(cmd, o->cluster);
    cmd->add_option("--rounds", o->rounds, "Ping round trips per peer and path");
    cmd->add_option("--stream", o->stream, "32 KB one-way messages per peer");
    cmd->add_option("--channels", o->channels, "Direct channels per peer (0..16)");
    cmd->add_option("--timeout-ms", o->timeoutMs, "Join, request and barrier timeout");
    cmd->add_option("--fail-rank", o->failRank, "This rank exits with status 3 after joining");
    cmd->add_option("--linger-ms", o->lingerMs, "Sleep this long before leaving");
    cmd->add_flag("!--no-stats", o->stats, "Do not print the statistics tables");
    cmd->callback([=, &exitCode] { exitCode = runNetTest(*o); });
}

}  // namespace vmdsm::app
