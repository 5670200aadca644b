// Multi-process tests: `vmdsm net-test` started by `vmdsm launch`, by OpenMPI's mpirun, with
// Slurm's variables, and from a host file. Every spawned process group has a deadline and is
// killed when it passes, so no test can hang.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "net/event_loop.h"
#include "net/socket.h"
#include "base/result.h"
#include "testutil/files.h"

extern char** environ;

namespace vmdsm::net {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

#ifdef VMDSM_BINARY
const std::string kVmdsm = VMDSM_BINARY;
#else
const std::string kVmdsm;
#endif

// Concatenation through append (GCC 12 warns falsely on chains of operator+ at -O3).
template <typename... Parts>
std::string cat(Parts&&... parts) {
    std::string s;
    ((s += toStringPart(std::forward<Parts>(parts))), ...);
    return s;
}

// This test program's temporary directory, removed when it exits (tests/testutil/files.h).
fs::path tempDir() { return testutil::programTempDir().path(); }

std::string secretFile() {
    fs::path p = tempDir() / "secret";
    if (!fs::exists(p)) {
        std::ofstream f(p, std::ios::binary);
        f << "launch-test-secret-0123456789abcdef";
    }
    ::chmod(p.c_str(), 0600);
    return p.string();
}

std::string findProgram(const std::string& name) {
    const char* path = std::getenv("PATH");
    std::string p = path ? path : "/usr/bin:/bin";
    size_t start = 0;
    while (start <= p.size()) {
        size_t end = p.find(':', start);
        if (end == std::string::npos) end = p.size();
        fs::path cand = fs::path(p.substr(start, end - start)) / name;
        if (::access(cand.c_str(), X_OK) == 0) return cand.string();
        start = end + 1;
    }
    return "";
}

// A spawned process (its own process group) with stdout+stderr captured.
struct Proc {
    pid_t pid = -1;
    int out = -1;
    std::string output;
    int status = -1;

    Proc() = default;
    Proc(Proc&& o) noexcept
        : pid(std::exchange(o.pid, -1)), out(std::exchange(o.out, -1)),
          output(std::move(o.output)), status(o.status) {}
    Proc(const Proc&) = delete;
    Proc& operator=(const Proc&) = delete;

    static Proc spawn(const std::vector<std::string>& argv, const std::vector<std::string>& extraEnv = {}) {
        Proc p;
        int fds[2];
        EXPECT_EQ(::pipe2(fds, O_CLOEXEC), 0);
        posix_spawn_file_actions_t fa;
        posix_spawn_file_actions_init(&fa);
        posix_spawn_file_actions_adddup2(&fa, fds[1], 1);
        posix_spawn_file_actions_adddup2(&fa, fds[1], 2);
        posix_spawnattr_t attr;
        posix_spawnattr_init(&attr);
        posix_spawnattr_setpgroup(&attr, 0);
        posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETPGROUP);
        std::vector<std::string> env;
        for (char** e = environ; *e; ++e) {
            std::string v(*e);
            // Do not let an outer launcher's or MPI's variables leak into the test's cluster.
            if (v.starts_with("VMDSM_") || v.starts_with("OMPI_") || v.starts_with("PMIX_") ||
                v.starts_with("SLURM_"))
                continue;
            env.push_back(v);
        }
        for (const auto& e : extraEnv) env.push_back(e);
        std::vector<char*> envp, args;
        for (auto& e : env) envp.push_back(e.data());
        envp.push_back(nullptr);
        std::vector<std::string> a = argv;
        for (auto& x : a) args.push_back(x.data());
        args.push_back(nullptr);
        int rc = ::posix_spawn(&p.pid, a[0].c_str(), &fa, &attr, args.data(), envp.data());
        EXPECT_EQ(rc, 0) << "spawning " << a[0];
        posix_spawn_file_actions_destroy(&fa);
        posix_spawnattr_destroy(&attr);
        ::close(fds[1]);
        p.out = fds[0];
        return p;
    }

    // Reads output until `pattern` has appeared `times` times or the deadline passes.
    bool waitForOutput(const std::string& pattern, int times, std::chrono::milliseconds timeout) {
        auto end = Clock::now() + timeout;
        for (;;) {
            size_t n = 0;
            for (size_t pos = output.find(pattern); pos != std::string::npos;
                 pos = output.find(pattern, pos + 1))
                ++n;
            if (int(n) >= times) return true;
            if (Clock::now() > end || out < 0) return false;
            pump(50);
        }
    }

    void pump(int ms) {
        if (out < 0) return;
        pollfd pfd{out, POLLIN, 0};
        if (::poll(&pfd, 1, ms) > 0) {
            char buf[8192];
            ssize_t n = ::read(out, buf, sizeof buf);
            if (n > 0) {
                output.append(buf, size_t(n));
            } else {
                ::close(out);
                out = -1;
            }
        }
    }

    // Waits for exit; past the deadline kills the whole group and fails.
    bool wait(std::chrono::milliseconds timeout) {
        auto end = Clock::now() + timeout;
        for (;;) {
            pump(20);
            int st = 0;
            pid_t r = ::waitpid(pid, &st, WNOHANG);
            if (r == pid) {
                status = st;
                while (out >= 0) pump(100);
                return true;
            }
            if (Clock::now() > end) {
                ::kill(-pid, SIGKILL);
                ::waitpid(pid, &st, 0);
                status = st;
                while (out >= 0) pump(100);
                return false;
            }
        }
    }
    int exitCode() const { return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status); }
    ~Proc() {
        if (pid > 0 && status == -1) {
            ::kill(-pid, SIGKILL);
            int st;
            ::waitpid(pid, &st, 0);
        }
        if (out >= 0) ::close(out);
    }
};

// Pids from the lines "net-test: rank R of N joined (SOURCE), pid P"; rank -1 means any.
std::vector<pid_t> reportedPids(const std::string& output, int rank = -1) {
    std::vector<pid_t> pids;
    const std::string mark = "net-test: rank ";
    for (size_t pos = output.find(mark); pos != std::string::npos;
         pos = output.find(mark, pos + 1)) {
        size_t eol = output.find('\n', pos);
        std::string line = output.substr(pos, eol == std::string::npos ? std::string::npos : eol - pos);
        size_t joined = line.find(" joined ("), pidAt = line.find("), pid ");
        if (joined == std::string::npos || pidAt == std::string::npos) continue;
        int r = std::atoi(line.c_str() + mark.size());
        if (rank >= 0 && r != rank) continue;
        pids.push_back(pid_t(std::atoi(line.c_str() + pidAt + 7)));
    }
    return pids;
}

bool alive(pid_t pid) { return ::kill(pid, 0) == 0 || errno != ESRCH; }

class Launch : public ::testing::Test {
protected:
    void SetUp() override {
        if (kVmdsm.empty() || ::access(kVmdsm.c_str(), X_OK) != 0)
            GTEST_SKIP() << "the vmdsm binary is not built (VMDSM_BINARY)";
        // Every rank runs the message layer's io_uring loop.
        if (std::string why = ioUringUnavailableReason(); !why.empty())
            GTEST_SKIP() << "io_uring unavailable: " << why;
    }
};

TEST_F(Launch, ThreeRanksExchangeEverything) {
    auto p = Proc::spawn({kVmdsm, "launch", "--nodes", "3", "--", "net-test", "--rounds", "20",
                          "--stream", "16"});
    ASSERT_TRUE(p.wait(60s)) << p.output;
    EXPECT_EQ(p.exitCode(), 0) << p.output;
    for (int r = 0; r < 3; ++r) {
        std::string ok = cat("[", r, "] net-test: rank ", r, " OK");
        EXPECT_NE(p.output.find(ok), std::string::npos) << p.output;
    }
    // Statistics are printed per rank and name the types.
    EXPECT_NE(p.output.find("[1]   bulk-reply"), std::string::npos) << p.output;
    EXPECT_NE(p.output.find("request latency"), std::string::npos);
    EXPECT_EQ(p.output.find("FAILED"), std::string::npos);
}

TEST_F(Launch, AFailingRankStopsTheOthersAndTheStatusSaysSo) {
    auto t0 = Clock::now();
    auto p = Proc::spawn({kVmdsm, "launch", "--nodes", "3", "--", "net-test", "--fail-rank", "1",
                          "--linger-ms", "60000", "--rounds", "5"});
    ASSERT_TRUE(p.wait(30s)) << p.output;
    EXPECT_EQ(p.exitCode(), 3) << p.output;
    EXPECT_LT(Clock::now() - t0, 20s);
    EXPECT_NE(p.output.find("rank 1 exited with status 3"), std::string::npos) << p.output;
    for (pid_t pid : reportedPids(p.output)) EXPECT_FALSE(alive(pid)) << pid;
}

TEST_F(Launch, SigtermIsForwardedToEveryRank) {
    auto p = Proc::spawn({kVmdsm, "launch", "--nodes", "3", "--", "net-test", "--rounds", "5",
                          "--stream", "2", "--linger-ms", "60000"});
    ASSERT_TRUE(p.waitForOutput("OK:", 3, 30s)) << p.output;
    auto pids = reportedPids(p.output);
    EXPECT_EQ(pids.size(), 3u) << p.output;
    auto t0 = Clock::now();
    ::kill(p.pid, SIGTERM);
    ASSERT_TRUE(p.wait(15s)) << p.output;
    EXPECT_LT(Clock::now() - t0, 10s);
    EXPECT_EQ(p.exitCode(), 128 + SIGTERM) << p.output;
    for (pid_t pid : pids) EXPECT_FALSE(alive(pid)) << pid;
}

// A rank killed with SIGKILL (no goodbye): the others are told by their peer-lost callback,
// and their final barrier fails, so they exit non-zero. Started as independent processes:
// under `vmdsm launch` the launcher would stop everybody at once instead.
TEST_F(Launch, KilledRankIsReportedByTheOthers) {
    std::string rdv = (tempDir() / "rendezvous-kill").string();
    fs::remove(rdv);
    std::vector<Proc> procs;
    for (int r = 0; r < 3; ++r)
        procs.push_back(Proc::spawn({kVmdsm, "net-test", "--rank", std::to_string(r), "--size",
                                     "3", "--rendezvous", rdv, "--secret-file", secretFile(),
                                     "--rounds", "5", "--stream", "2", "--no-stats",
                                     "--linger-ms", "2000", "--timeout-ms", "8000"}));
    for (auto& p : procs) ASSERT_TRUE(p.waitForOutput("OK:", 1, 30s)) << p.output;
    ::kill(procs[2].pid, SIGKILL);
    ASSERT_TRUE(procs[2].wait(10s));
    for (int r = 0; r < 2; ++r) {
        auto& p = procs[size_t(r)];
        ASSERT_TRUE(p.wait(30s)) << p.output;
        EXPECT_NE(p.exitCode(), 0) << p.output;
        EXPECT_NE(p.output.find("rank 2 is gone: connection closed by the peer"), std::string::npos)
            << p.output;
    }
}

TEST_F(Launch, MissingSubcommandIsAnError) {
    auto p = Proc::spawn({kVmdsm, "launch", "--nodes", "2"});
    ASSERT_TRUE(p.wait(10s));
    EXPECT_NE(p.exitCode(), 0);
}

// OpenMPI's mpirun starts the ranks; rank 0 publishes its address in a rendezvous file.
TEST_F(Launch, MpirunWithRendezvousFile) {
    std::string mpirun = findProgram("mpirun");
    if (mpirun.empty()) GTEST_SKIP() << "mpirun not installed (package openmpi-bin)";
    std::string rdv = (tempDir() / "rendezvous-mpi").string();
    fs::remove(rdv);
    auto p = Proc::spawn({mpirun, "--allow-run-as-root", "--oversubscribe", "-np", "3", kVmdsm,
                          "net-test", "--rendezvous", rdv, "--secret-file", secretFile(),
                          "--rounds", "10", "--stream", "8", "--no-stats"});
    ASSERT_TRUE(p.wait(90s)) << p.output;
    EXPECT_EQ(p.exitCode(), 0) << p.output;
    for (int r = 0; r < 3; ++r)
        EXPECT_NE(p.output.find(cat("net-test: rank ", r, " OK")), std::string::npos)
            << p.output;
    EXPECT_NE(p.output.find("joined (mpirun)"), std::string::npos) << p.output;
}

// mpirun again, with rank 0's address given by a flag (a port that was free a moment ago).
TEST_F(Launch, MpirunWithCoordinatorFlag) {
    std::string mpirun = findProgram("mpirun");
    if (mpirun.empty()) GTEST_SKIP() << "mpirun not installed (package openmpi-bin)";
    auto l = listenOn(HostPort{"127.0.0.1", 0});
    ASSERT_TRUE(l);
    uint16_t port = localAddress(l->get())->port;
    l->reset();
    auto p = Proc::spawn({mpirun, "--allow-run-as-root", "--oversubscribe", "-np", "2", kVmdsm,
                          "net-test", "--coordinator", cat("127.0.0.1:", port),
                          "--secret-file", secretFile(), "--rounds", "10", "--no-stats"});
    ASSERT_TRUE(p.wait(90s)) << p.output;
    EXPECT_EQ(p.exitCode(), 0) << p.output;
    EXPECT_NE(p.output.find("net-test: rank 1 OK"), std::string::npos) << p.output;
}

// Slurm's srun sets SLURM_PROCID/SLURM_NTASKS; srun itself is not installed, so the test
// starts the processes with those variables.
TEST_F(Launch, SrunEnvironmentWithRendezvousFile) {
    std::string rdv = (tempDir() / "rendezvous-srun").string();
    fs::remove(rdv);
    std::vector<Proc> procs;
    for (int r = 0; r < 3; ++r)
        procs.push_back(Proc::spawn({kVmdsm, "net-test", "--rendezvous", rdv, "--secret-file",
                                     secretFile(), "--rounds", "10", "--no-stats"},
                                    {cat("SLURM_PROCID=", r), "SLURM_NTASKS=3"}));
    for (int r = 0; r < 3; ++r) {
        auto& p = procs[size_t(r)];
        ASSERT_TRUE(p.wait(60s)) << p.output;
        EXPECT_EQ(p.exitCode(), 0) << p.output;
        EXPECT_NE(p.output.find("joined (srun)"), std::string::npos) << p.output;
    }
}

TEST_F(Launch, HostFile) {
    std::vector<uint16_t> ports;
    std::vector<Fd> hold;
    for (int r = 0; r < 3; ++r) {
        auto l = listenOn(HostPort{"127.0.0.1", 0});
        ASSERT_TRUE(l);
        ports.push_back(localAddress(l->get())->port);
        hold.push_back(std::move(*l));
    }
    hold.clear();  // free the ports for the ranks (SO_REUSEADDR on both sides)
    fs::path hosts = tempDir() / "hosts";
    {
        std::ofstream f(hosts);
        for (auto port : ports) f << "127.0.0.1:" << port << "\n";
    }
    std::vector<Proc> procs;
    for (int r = 0; r < 3; ++r)
        procs.push_back(Proc::spawn({kVmdsm, "net-test", "--hostfile", hosts.string(), "--rank",
                                     std::to_string(r), "--secret-file", secretFile(), "--rounds",
                                     "10", "--no-stats"}));
    for (auto& p : procs) {
        ASSERT_TRUE(p.wait(60s)) << p.output;
        EXPECT_EQ(p.exitCode(), 0) << p.output;
        EXPECT_NE(p.output.find("joined (hostfile)"), std::string::npos) << p.output;
    }
}

TEST_F(Launch, WrongSecretIsRefused) {
    std::string rdv = (tempDir() / "rendezvous-wrong").string();
    fs::remove(rdv);
    fs::path other = tempDir() / "other-secret";
    {
        std::ofstream f(other, std::ios::binary);
        f << "a-completely-different-secret-value";
    }
    ::chmod(other.c_str(), 0600);
    auto p0 = Proc::spawn({kVmdsm, "net-test", "--rank", "0", "--size", "2", "--rendezvous", rdv,
                           "--secret-file", secretFile(), "--timeout-ms", "3000"});
    auto p1 = Proc::spawn({kVmdsm, "net-test", "--rank", "1", "--size", "2", "--rendezvous", rdv,
                           "--secret-file", other.string(), "--timeout-ms", "3000"});
    ASSERT_TRUE(p0.wait(30s)) << p0.output;
    ASSERT_TRUE(p1.wait(30s)) << p1.output;
    EXPECT_NE(p0.exitCode(), 0);
    EXPECT_NE(p1.exitCode(), 0);
    EXPECT_NE(p0.output.find("refused a connection"), std::string::npos) << p0.output;
    EXPECT_NE(p1.output.find("secret"), std::string::npos) << p1.output;
}

}  // namespace
}  // namespace vmdsm::net
