// Bootstrap (rank/size/addresses from launcher, mpirun, srun, host files, rendezvous files),
// secrets, the HMAC handshake, and the statistics histogram.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <thread>

#include "net/auth.h"
#include "net/bootstrap.h"
#include "net/hello_check.h"
#include "net/message_limits.h"
#include "net/socket.h"
#include "net/stats.h"
#include "testutil/files.h"

namespace vmdsm::net {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

// This test program's temporary directory, removed when it exits (tests/testutil/files.h).
fs::path tempDir() { return testutil::programTempDir().path(); }

std::string writeSecret(const std::string& name, std::string content, mode_t mode = 0600) {
    fs::path p = tempDir() / name;
    {
        std::ofstream f(p, std::ios::binary | std::ios::trunc);
        f << content;
    }
    ::chmod(p.c_str(), mode);
    return p.string();
}

Environment envOf(std::map<std::string, std::string> vars) {
    auto shared = std::make_shared<std::map<std::string, std::string>>(std::move(vars));
    return [shared](const char* name) -> const char* {
        auto it = shared->find(name);
        return it == shared->end() ? nullptr : it->second.c_str();
    };
}

TEST(HostPort, ParsesAndPrints) {
    auto a = HostPort::parse("node7:4000");
    ASSERT_TRUE(a) << a.message();
    EXPECT_EQ(a->host, "node7");
    EXPECT_EQ(a->port, 4000);
    auto b = HostPort::parse("[::1]:99");
    ASSERT_TRUE(b);
    EXPECT_EQ(b->host, "::1");
    EXPECT_EQ(b->toString(), "[::1]:99");
    EXPECT_FALSE(HostPort::parse("node7"));
    EXPECT_TRUE(HostPort::parse("node7", true));
    EXPECT_FALSE(HostPort::parse("node7:99999"));
    EXPECT_FALSE(HostPort::parse(":80"));
    EXPECT_FALSE(HostPort::parse("::1:80"));
    EXPECT_FALSE(HostPort::parse("a:b"));
}

TEST(Bootstrap, SingleProcessByDefault) {
    auto c = resolveCluster({}, envOf({}));
    ASSERT_TRUE(c) << c.message();
    EXPECT_EQ(c->rank, 0);
    EXPECT_EQ(c->size, 1);
    EXPECT_EQ(c->listen.host, "127.0.0.1");
    EXPECT_EQ(c->listen.port, 0);
}

TEST(Bootstrap, LauncherEnvironment) {
    int fds[2];
    ASSERT_EQ(::pipe(fds), 0);
    // A secret in a memfd-like descriptor: a regular file's fd works the same way for pread.
    std::string path = writeSecret("launcher-secret", "0123456789abcdef0123");
    int fd = ::open(path.c_str(), O_RDONLY);
    ASSERT_GE(fd, 0);
    auto c = resolveCluster({}, envOf({{"VMDSM_RANK", "2"},
                                       {"VMDSM_SIZE", "3"},
                                       {"VMDSM_COORDINATOR", "127.0.0.1:5555"},
                                       {"VMDSM_LISTEN_HOST", "127.0.0.1"},
                                       {"VMDSM_SECRET_FD", std::to_string(fd)},
                                       {"OMPI_COMM_WORLD_RANK", "0"},
                                       {"OMPI_COMM_WORLD_SIZE", "9"}}));
    ASSERT_TRUE(c) << c.message();
    EXPECT_EQ(c->source, "launch");
    EXPECT_EQ(c->rank, 2);
    EXPECT_EQ(c->size, 3);
    ASSERT_TRUE(c->coordinator);
    EXPECT_EQ(c->coordinator->port, 5555);
    EXPECT_EQ(c->secret.size(), 20u);
    EXPECT_EQ(c->listenFd, -1);  // only rank 0 inherits the listening socket
    ::close(fd);
    ::close(fds[0]);
    ::close(fds[1]);
}

TEST(Bootstrap, MpirunAndSrunEnvironments) {
    std::string secret = writeSecret("mpi-secret", "a-secret-of-enough-bytes");
    BootstrapOptions o;
    o.secretFile = secret;
    o.rendezvousFile = "/shared/rdv";
    auto m = resolveCluster(o, envOf({{"OMPI_COMM_WORLD_RANK", "1"}, {"OMPI_COMM_WORLD_SIZE", "4"}}));
    ASSERT_TRUE(m) << m.message();
    EXPECT_EQ(m->source, "mpirun");
    EXPECT_EQ(m->rank, 1);
    EXPECT_EQ(m->size, 4);
    EXPECT_EQ(m->rendezvousFile, "/shared/rdv");
    auto s = resolveCluster(o, envOf({{"SLURM_PROCID", "3"}, {"SLURM_NTASKS", "4"}}));
    ASSERT_TRUE(s) << s.message();
    EXPECT_EQ(s->source, "srun");
    EXPECT_EQ(s->rank, 3);
    // Explicit flags win over the environment.
    o.rank = 0;
    o.size = 2;
    auto e = resolveCluster(o, envOf({{"SLURM_PROCID", "3"}, {"SLURM_NTASKS", "4"}}));
    ASSERT_TRUE(e) << e.message();
    EXPECT_EQ(e->rank, 0);
    EXPECT_EQ(e->size, 2);
}

TEST(Bootstrap, MpichIntelMpiAndPmixEnvironments) {
    BootstrapOptions o;
    o.secretFile = writeSecret("pmi-secret", "a-secret-of-enough-bytes");
    o.rendezvousFile = "/shared/rdv";
    // MPICH's Hydra and Intel MPI's mpiexec.
    auto m = resolveCluster(o, envOf({{"PMI_RANK", "2"}, {"PMI_SIZE", "3"}}));
    ASSERT_TRUE(m) << m.message();
    EXPECT_EQ(m->source, "mpiexec");
    EXPECT_EQ(m->rank, 2);
    EXPECT_EQ(m->size, 3);
    // PMIx: PMIX_RANK, the size from PMIX_SIZE or from the launcher that set it.
    struct Case {
        std::map<std::string, std::string> env;
        const char* source;
    };
    const Case cases[] = {
        {{{"PMIX_RANK", "1"}, {"PMIX_SIZE", "4"}}, "pmix"},
        {{{"PMIX_RANK", "1"}, {"OMPI_COMM_WORLD_SIZE", "4"}}, "mpirun"},
        {{{"PMIX_RANK", "1"}, {"PMI_SIZE", "4"}}, "pmix"},
        {{{"PMIX_RANK", "1"}, {"SLURM_NTASKS", "4"}}, "srun"},
        // Open MPI 5 sets its own pair and PMIX_RANK: the same rank either way.
        {{{"PMIX_RANK", "1"}, {"OMPI_COMM_WORLD_RANK", "1"}, {"OMPI_COMM_WORLD_SIZE", "4"}},
         "mpirun"},
    };
    for (const Case& c : cases) {
        auto r = resolveCluster(o, envOf(c.env));
        ASSERT_TRUE(r) << r.message();
        EXPECT_EQ(r->source, c.source);
        EXPECT_EQ(r->rank, 1);
        EXPECT_EQ(r->size, 4);
    }
    // A rank alone: refused, naming what is missing, unless --size gives the size.
    auto alone = resolveCluster(o, envOf({{"PMIX_RANK", "1"}}));
    ASSERT_FALSE(alone);
    EXPECT_NE(alone.message().find("PMIX_RANK is set but"), std::string::npos) << alone.message();
    EXPECT_NE(alone.message().find("--size"), std::string::npos) << alone.message();
    BootstrapOptions sized = o;
    sized.size = 4;
    auto withSize = resolveCluster(sized, envOf({{"PMI_RANK", "3"}}));
    ASSERT_TRUE(withSize) << withSize.message();
    EXPECT_EQ(withSize->rank, 3);
    EXPECT_EQ(withSize->size, 4);
    EXPECT_EQ(withSize->source, "mpiexec");
    // A value that is not a number names its variable.
    auto bad = resolveCluster(o, envOf({{"PMI_RANK", "two"}, {"PMI_SIZE", "3"}}));
    ASSERT_FALSE(bad);
    EXPECT_NE(bad.message().find("PMI_RANK"), std::string::npos) << bad.message();
}

TEST(Bootstrap, CoordinatorFlagIsWhereRankZeroListens) {
    BootstrapOptions o;
    o.secretFile = writeSecret("coord-secret", "a-secret-of-enough-bytes");
    o.coordinator = "127.0.0.1:4567";
    auto r0 = resolveCluster(o, envOf({{"OMPI_COMM_WORLD_RANK", "0"}, {"OMPI_COMM_WORLD_SIZE", "2"}}));
    ASSERT_TRUE(r0) << r0.message();
    EXPECT_EQ(r0->listen.port, 4567);
    auto r1 = resolveCluster(o, envOf({{"OMPI_COMM_WORLD_RANK", "1"}, {"OMPI_COMM_WORLD_SIZE", "2"}}));
    ASSERT_TRUE(r1);
    EXPECT_EQ(r1->listen.port, 0);
    EXPECT_EQ(r1->coordinator->port, 4567);
}

TEST(Bootstrap, RefusesIncompleteOrInsecureSetups) {
    BootstrapOptions o;
    // No secret for a real cluster.
    o.rendezvousFile = "/tmp/x";
    auto a = resolveCluster(o, envOf({{"OMPI_COMM_WORLD_RANK", "1"}, {"OMPI_COMM_WORLD_SIZE", "2"}}));
    ASSERT_FALSE(a);
    EXPECT_NE(a.message().find("secret"), std::string::npos);
    // No way to find rank 0.
    o.rendezvousFile.clear();
    o.secretFile = writeSecret("ok-secret", "a-secret-of-enough-bytes");
    auto b = resolveCluster(o, envOf({{"OMPI_COMM_WORLD_RANK", "1"}, {"OMPI_COMM_WORLD_SIZE", "2"}}));
    ASSERT_FALSE(b);
    EXPECT_NE(b.message().find("rank 0"), std::string::npos);
    // Rank out of range.
    o.coordinator = "h:1";
    EXPECT_FALSE(resolveCluster(o, envOf({{"OMPI_COMM_WORLD_RANK", "5"}, {"OMPI_COMM_WORLD_SIZE", "2"}})));
    // A secret file others may read, and one that is too short.
    EXPECT_FALSE(readSecretFile(writeSecret("open-secret", "a-secret-of-enough-bytes", 0644)));
    auto shortSecret = readSecretFile(writeSecret("short-secret", "short"));
    ASSERT_FALSE(shortSecret);
    EXPECT_NE(shortSecret.message().find("16"), std::string::npos);
}

TEST(Bootstrap, HostFile) {
    fs::path p = tempDir() / "hosts";
    {
        std::ofstream f(p);
        f << "# three ranks\n127.0.0.1:7000\n\n  127.0.0.1:7001  # second\n[::1]:7002\n";
    }
    auto hosts = readHostFile(p.string());
    ASSERT_TRUE(hosts) << hosts.message();
    ASSERT_EQ(hosts->size(), 3u);
    EXPECT_EQ((*hosts)[2].host, "::1");
    BootstrapOptions o;
    o.hostFile = p.string();
    o.rank = 1;
    o.secretFile = writeSecret("hf-secret", "a-secret-of-enough-bytes");
    auto c = resolveCluster(o, envOf({}));
    ASSERT_TRUE(c) << c.message();
    EXPECT_EQ(c->size, 3);
    EXPECT_EQ(c->listen.port, 7001);
    EXPECT_EQ(c->coordinator->port, 7000);
    EXPECT_EQ(c->source, "hostfile");
    ASSERT_EQ(c->hostFile.size(), 3u);  // for naming a rank that never joins
    EXPECT_EQ(c->hostFile[2].port, 7002);
    // The rank may come from mpirun instead of --rank.
    o.rank.reset();
    auto m = resolveCluster(o, envOf({{"OMPI_COMM_WORLD_RANK", "2"}, {"OMPI_COMM_WORLD_SIZE", "3"}}));
    ASSERT_TRUE(m) << m.message();
    EXPECT_EQ(m->listen.port, 7002);
    // Size mismatch and bad lines are errors naming the file.
    o.size = 4;
    o.rank = 0;
    EXPECT_FALSE(resolveCluster(o, envOf({})));
    {
        std::ofstream f(p);
        f << "127.0.0.1:7000\nnot-an-address\n";
    }
    auto bad = readHostFile(p.string());
    ASSERT_FALSE(bad);
    EXPECT_NE(bad.message().find("line 2"), std::string::npos);
}

TEST(Bootstrap, RendezvousFileIsAtomicAndPolled) {
    std::string path = (tempDir() / "rendezvous").string();
    fs::remove(path);
    auto missing = waitForRendezvousFile(path, 50ms);
    ASSERT_FALSE(missing);
    EXPECT_NE(missing.message().find("rank 0"), std::string::npos);
    std::thread writer([&] {
        std::this_thread::sleep_for(100ms);
        ASSERT_TRUE(writeRendezvousFile(path, HostPort{"10.0.0.5", 4242}));
    });
    auto t0 = std::chrono::steady_clock::now();
    auto got = waitForRendezvousFile(path, 5000ms);
    writer.join();
    ASSERT_TRUE(got) << got.message();
    EXPECT_EQ(got->host, "10.0.0.5");
    EXPECT_EQ(got->port, 4242);
    EXPECT_LT(std::chrono::steady_clock::now() - t0, 2000ms);
    // No temporary file is left behind.
    for (const auto& e : fs::directory_iterator(tempDir()))
        EXPECT_EQ(e.path().filename().string().find("rendezvous.tmp"), std::string::npos);
}

TEST(Secret, GeneratedSecretsDiffer) {
    auto a = generateSecret(32);
    auto b = generateSecret(32);
    ASSERT_TRUE(a && b);
    EXPECT_NE(*a, *b);
}

// ---- handshake ----

struct SocketPair {
    Fd a, b;
    SocketPair() {
        int s[2];
        EXPECT_EQ(::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, s), 0);
        a.reset(s[0]);
        b.reset(s[1]);
    }
};

Hello helloFor(int from, int to, int size) {
    Hello h;
    h.clusterSize = uint32_t(size);
    h.fromRank = from;
    h.toRank = to;
    h.nonce = randomNonce();
    return h;
}

TEST(Auth, HelloRoundTripAndValidation) {
    Hello h = helloFor(3, 1, 4);
    h.purpose = ConnectionPurpose::kChannel;
    h.channelIndex = 2;
    auto b = encodeHello(h);
    auto d = decodeHello(b);
    ASSERT_TRUE(d) << d.message();
    EXPECT_EQ(d->fromRank, 3);
    EXPECT_EQ(d->toRank, 1);
    EXPECT_EQ(d->purpose, ConnectionPurpose::kChannel);
    EXPECT_EQ(d->channelIndex, 2);
    EXPECT_EQ(d->nonce, h.nonce);
    b[0] = std::byte{'X'};
    EXPECT_FALSE(decodeHello(b));
}

TEST(Auth, MacsDependOnRoleSecretAndNonce) {
    std::vector<uint8_t> s1(32, 1), s2(32, 2);
    auto hello = encodeHello(helloFor(1, 0, 2));
    Nonce n1 = randomNonce(), n2 = randomNonce();
    EXPECT_TRUE(macEqual(acceptorMac(s1, hello, n1), acceptorMac(s1, hello, n1)));
    EXPECT_FALSE(macEqual(acceptorMac(s1, hello, n1), connectorMac(s1, hello, n1)));
    EXPECT_FALSE(macEqual(acceptorMac(s1, hello, n1), acceptorMac(s2, hello, n1)));
    EXPECT_FALSE(macEqual(acceptorMac(s1, hello, n1), acceptorMac(s1, hello, n2)));
    // RFC 4231 test case 2: HMAC-SHA256(key "Jefe", "what do ya want for nothing?").
    std::string key = "Jefe", msg = "what do ya want for nothing?";
    std::span<const std::byte> parts[] = {std::as_bytes(std::span(msg))};
    Mac m = hmacSha256(std::span(reinterpret_cast<const uint8_t*>(key.data()), key.size()), parts);
    EXPECT_EQ(m[0], 0x5b);
    EXPECT_EQ(m[1], 0xdc);
    EXPECT_EQ(m[31], 0x43);
}

TEST(Auth, HandshakeSucceedsWithTheSameSecret) {
    SocketPair sp;
    std::vector<uint8_t> secret(32, 7);
    auto deadline = std::chrono::steady_clock::now() + 5s;
    Result<Hello> accepted = fail("not run");
    std::thread acceptor([&] { accepted = acceptHandshake(sp.b.get(), secret, 0, 3, deadline); });
    Status s = connectHandshake(sp.a.get(), secret, helloFor(2, 0, 3), deadline);
    acceptor.join();
    EXPECT_TRUE(s) << s.message();
    ASSERT_TRUE(accepted) << accepted.message();
    EXPECT_EQ(accepted->fromRank, 2);
    // Nothing beyond the handshake was read: a frame written afterwards is still there.
    const char x = 'x';
    ASSERT_EQ(::write(sp.a.get(), &x, 1), 1);
    char y = 0;
    ASSERT_EQ(::read(sp.b.get(), &y, 1), 1);
    EXPECT_EQ(y, 'x');
}

TEST(Auth, HandshakeFailsWithADifferentSecretOrWrongTarget) {
    auto deadline = std::chrono::steady_clock::now() + 5s;
    {
        SocketPair sp;
        std::vector<uint8_t> mine(32, 7), theirs(32, 8);
        Result<Hello> accepted = fail("not run");
        std::thread acceptor([&] {
            accepted = acceptHandshake(sp.b.get(), theirs, 0, 3, deadline);
            sp.b.reset();  // a refused connection is closed
        });
        Status s = connectHandshake(sp.a.get(), mine, helloFor(2, 0, 3), deadline);
        sp.a.reset();  // as join() does: a failed connection is closed at once
        acceptor.join();
        EXPECT_FALSE(s);
        EXPECT_NE(s.message().find("secret"), std::string::npos) << s.message();
        EXPECT_EQ(s.code(), ErrorCode::kAuth) << s.message();
        EXPECT_FALSE(accepted);
    }
    {
        SocketPair sp;
        std::vector<uint8_t> secret(32, 7);
        Result<Hello> accepted = fail("not run");
        std::thread acceptor([&] {
            accepted = acceptHandshake(sp.b.get(), secret, 1, 3, deadline);
            sp.b.reset();
        });
        Status s = connectHandshake(sp.a.get(), secret, helloFor(2, 0, 3), deadline);
        acceptor.join();
        EXPECT_FALSE(s);
        EXPECT_NE(s.code(), ErrorCode::kAuth) << s.message();  // a refusal, not a wrong secret
        ASSERT_FALSE(accepted);
        EXPECT_NE(accepted.message().find("does not fit"), std::string::npos);
    }
}

TEST(Auth, GarbageOrSilenceIsRefusedWithinTheDeadline) {
    std::vector<uint8_t> secret(32, 7);
    {
        SocketPair sp;
        const char junk[] = "GET / HTTP/1.1\r\nHost: x\r\n\r\n";
        ASSERT_GT(::write(sp.a.get(), junk, sizeof junk), 0);
        auto r = acceptHandshake(sp.b.get(), secret, 0, 2, std::chrono::steady_clock::now() + 2s);
        ASSERT_FALSE(r);
    }
    {
        SocketPair sp;
        auto t0 = std::chrono::steady_clock::now();
        auto r = acceptHandshake(sp.b.get(), secret, 0, 2, t0 + 200ms);
        ASSERT_FALSE(r);
        EXPECT_NE(r.message().find("timed out"), std::string::npos) << r.message();
        EXPECT_LT(std::chrono::steady_clock::now() - t0, 2s);
    }
}

// ---- histogram ----

// An authenticated Hello is held against the cluster's configuration and what
// has arrived so far; each refusal names the field (ErrorCode::kRefused).
TEST(HelloCheck, EveryFieldIsHeldAgainstTheCluster) {
    auto hello = [](int from, int to, ConnectionPurpose p, int index, uint32_t size = 4) {
        Hello h;
        h.clusterSize = size;
        h.fromRank = from;
        h.toRank = to;
        h.purpose = p;
        h.channelIndex = uint8_t(index);
        return h;
    };
    const auto M = ConnectionPurpose::kMesh, C = ConnectionPurpose::kChannel;
    std::vector<PeerJoinState> peers(4);
    for (auto& p : peers) p.channels = 1;  // everybody registered one channel per peer
    struct Case {
        const char* name;
        Hello h;
        int rank;
        const char* expect;  // "" = accepted
    };
    const Case cases[] = {
        {"a channel in range", hello(2, 0, C, 0), 0, ""},
        {"a mesh connection from a higher rank", hello(3, 1, M, 0), 1, ""},
        {"the issue's channel index 5 of 1", hello(1, 0, C, 5), 0, "channel index 5"},
        {"a channel index beyond the limit", hello(1, 0, C, 200), 0, "beyond the limit"},
        {"a rank beyond the size", hello(7, 0, C, 0), 0, "from rank 7"},
        {"a negative rank", hello(-1, 0, M, 0), 0, "from rank -1"},
        {"itself", hello(2, 2, M, 0), 2, "from rank 2"},
        {"another cluster size", hello(1, 0, C, 0, 5), 0, "cluster of 5"},
        {"another target", hello(1, 3, C, 0), 0, "addressed to rank 3"},
        {"a mesh connection from a lower rank", hello(1, 2, M, 0), 2, "lower rank 1"},
        {"a mesh connection with a channel index", hello(3, 0, M, 2), 0, "channel index 2"},
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(c.name);
        Status s = checkHello(c.h, c.rank, 4, peers);
        if (!*c.expect) {
            EXPECT_TRUE(s) << s.message();
            continue;
        }
        ASSERT_FALSE(s);
        EXPECT_EQ(s.code(), ErrorCode::kRefused);
        EXPECT_NE(s.message().find(c.expect), std::string::npos) << s.message();
    }
    // What has arrived already: a duplicate rank's second mesh connection, a second channel 0.
    peers[3].mesh = true;
    peers[2].channelIndices = {0};
    Status s = checkHello(hello(3, 0, M, 0), 0, 4, peers);
    EXPECT_NE(s.message().find("second mesh connection from rank 3"), std::string::npos)
        << s.message();
    s = checkHello(hello(2, 0, C, 0), 0, 4, peers);
    EXPECT_NE(s.message().find("second channel 0 from rank 2"), std::string::npos) << s.message();
    // Rank 0 knows every registered rank's count: a channel of an unregistered rank is refused.
    peers[1].channels = -1;
    s = checkHello(hello(1, 0, C, 0), 0, 4, peers);
    EXPECT_NE(s.message().find("has not registered"), std::string::npos) << s.message();
    // Other ranks may see a channel before the peer table: held to the limit now...
    EXPECT_TRUE(checkHello(hello(1, 2, C, 5), 2, 4, peers));
    EXPECT_FALSE(checkHello(hello(1, 2, C, limits::kMaxChannelsPerPeer), 2, 4, peers));
    // ...and to the count once it is known.
    PeerJoinState known;
    known.channels = 1;
    EXPECT_TRUE(checkHeldChannel(1, 0, known));
    s = checkHeldChannel(1, 5, known);
    EXPECT_NE(s.message().find("opens 1 channel(s)"), std::string::npos) << s.message();
    // Registrations.
    EXPECT_TRUE(checkRegistration(PeerEntry{"127.0.0.1", 4000, 1}, 1));
    s = checkRegistration(PeerEntry{"127.0.0.1", 4000, 200}, 1);
    EXPECT_NE(s.message().find("200 channels"), std::string::npos) << s.message();
    EXPECT_FALSE(checkRegistration(PeerEntry{"", 4000, 1}, 1));
}

TEST(LatencyHistogram, BucketsAreMonotonicAndQuantilesClose) {
    int prev = -1;
    for (uint64_t ns = 1; ns < (uint64_t(1) << 40); ns = ns * 9 / 8 + 1) {
        int b = LatencyHistogram::bucketOf(ns);
        EXPECT_GE(b, prev);
        prev = b;
        if (ns >= 512 && b < LatencyHistogram::kBuckets - 1) {
            EXPECT_LE(LatencyHistogram::bucketLowerNs(b), ns);
            EXPECT_GT(LatencyHistogram::bucketLowerNs(b + 1), ns);
        }
    }
    LatencyHistogram h;
    for (int i = 1; i <= 1000; ++i) h.add(uint64_t(i) * 1000);  // 1..1000 us
    EXPECT_EQ(h.count(), 1000u);
    EXPECT_NEAR(h.quantileMicros(0.5), 500, 500 * 0.07);
    EXPECT_NEAR(h.quantileMicros(0.99), 990, 990 * 0.07);
    EXPECT_NEAR(h.meanMicros(), 500.5, 0.01);
    EXPECT_DOUBLE_EQ(h.minMicros(), 1);
    EXPECT_DOUBLE_EQ(h.maxMicros(), 1000);
    AtomicLatencyHistogram a;
    for (int i = 1; i <= 1000; ++i) a.add(uint64_t(i) * 1000);
    EXPECT_EQ(a.snapshot().count(), 1000u);
    EXPECT_DOUBLE_EQ(a.snapshot().quantileMicros(0.5), h.quantileMicros(0.5));
}

}  // namespace
}  // namespace vmdsm::net
