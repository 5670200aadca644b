// Running the real `vmdsm` program (and mpirun) from the cluster tests: spawn with a hard
// timeout, output captured to a file, a fresh temporary directory per test.
#pragma once

#include <fcntl.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace vmdsm::testing {

inline std::string vmdsmProgram() {
    // The test binary is <build>/tests/cluster/cluster_tests; the program is <build>/vmdsm.
    std::error_code ec;
    const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
    const auto p = self.parent_path().parent_path().parent_path() / "vmdsm";
    return std::filesystem::exists(p) ? p.string() : std::string();
}

struct ProgramResult {
    int status = -1;  // exit code, or 128 + signal
    std::string output;
};

// Runs argv (argv[0] a path, or a name looked up in PATH) in its own process group, stdout and
// stderr into `logPath`; kills the group after `timeout`. `whileRunning` runs once it started.
inline ProgramResult runProgram(const std::vector<std::string>& args, std::chrono::seconds timeout,
                                const std::string& logPath,
                                const std::function<void(pid_t)>& whileRunning = {}) {
    std::vector<char*> argv;
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, logPath.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&fa, 1, 2);
    posix_spawnattr_t attr;
    posix_spawnattr_init(&attr);
    posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETPGROUP);
    posix_spawnattr_setpgroup(&attr, 0);
    pid_t pid = -1;
    ProgramResult r;
    const int rc = posix_spawnp(&pid, argv[0], &fa, &attr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    posix_spawnattr_destroy(&attr);
    if (rc != 0) {
        r.output = "cannot start " + args[0] + "\n";
        return r;
    }
    if (whileRunning) whileRunning(pid);
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    int st = 0;
    for (;;) {
        if (waitpid(pid, &st, WNOHANG) == pid) break;
        if (std::chrono::steady_clock::now() > deadline) {
            kill(-pid, SIGKILL);
            waitpid(pid, &st, 0);
            r.output = "TIMEOUT\n";
            break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    r.status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    std::ifstream in(logPath);
    std::stringstream ss;
    ss << in.rdbuf();
    r.output += ss.str();
    return r;
}

// A loopback port that was free a moment ago (bound to port 0, then closed).
inline int freeLoopbackPort() {
    int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = 0;
    socklen_t len = sizeof a;
    int port = -1;
    if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
        ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0)
        port = ntohs(a.sin_port);
    ::close(fd);
    return port;
}

// Processes whose command line contains `tag` (a run's own marker, e.g. in a file name).
inline int processesNaming(const std::string& tag) {
    int n = 0;
    for (const auto& e : std::filesystem::directory_iterator("/proc")) {
        std::ifstream cmd(e.path() / "cmdline");
        std::string s((std::istreambuf_iterator<char>(cmd)), std::istreambuf_iterator<char>());
        if (s.find(tag) != std::string::npos) ++n;
    }
    return n;
}

// Waits up to `timeout` for every process naming `tag` to be gone; returns how many remain.
inline int waitForNoProcessNaming(const std::string& tag, std::chrono::seconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    int n = processesNaming(tag);
    while (n > 0 && std::chrono::steady_clock::now() < deadline) {
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
        n = processesNaming(tag);
    }
    return n;
}

// After a run was stopped (Ctrl-C): within 10 s no process names `tag`, and nothing named vmdsm
// is in /dev/shm (the DSM uses anonymous memory and memfds only).
inline void expectNoProcessOrSharedMemoryLeft(const std::string& tag) {
    EXPECT_EQ(waitForNoProcessNaming(tag, std::chrono::seconds(10)), 0)
        << "processes left after Ctrl-C";
    for (const auto& e : std::filesystem::directory_iterator("/dev/shm"))
        EXPECT_EQ(e.path().string().find("vmdsm"), std::string::npos) << e.path();
}

// Ctrl-C for a run started by runProgram (its whileRunning): waits up to `timeout` for
// `ready()` (polled every `every`), then sends SIGINT to `pid`.
inline void interruptWhen(pid_t pid, const std::function<bool()>& ready,
                          std::chrono::seconds timeout, std::chrono::milliseconds every) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < deadline && !ready())
        std::this_thread::sleep_for(every);
    kill(pid, SIGINT);
}

// A fresh, empty directory for the running test: <tmp>/<prefix>-<pid>-<test name>.
inline std::filesystem::path freshTestDirectory(const std::string& prefix) {
    const std::filesystem::path d =
        std::filesystem::temp_directory_path() /
        (prefix + "-" + std::to_string(getpid()) + "-" +
         ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(d);
    std::filesystem::create_directories(d);
    return d;
}

inline std::string readText(const std::filesystem::path& p) {
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

}  // namespace vmdsm::testing
