#include "testutil/programs.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <thread>

extern char** environ;

namespace vmdsm::testutil {

namespace fs = std::filesystem;

std::string vmdsmProgram() {
    return fs::exists(VMDSM_PROGRAM_PATH) ? std::string(VMDSM_PROGRAM_PATH) : std::string();
}

RunResult runVmdsm(const TempDir& io, const std::string& args) {
    const std::string out = io.file("stdout"), err = io.file("stderr");
    const std::string cmd = std::string(VMDSM_PROGRAM_PATH) + " " + args + " >" + out + " 2>" + err;
    const int rc = std::system(cmd.c_str());
    return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, readFile(out), readFile(err)};
}

RunResult runVmdsm(const std::string& args) { return runVmdsm(programTempDir(), args); }

void execVmdsm(const std::vector<std::string>& args) {
    std::vector<char*> argv;
    argv.push_back(const_cast<char*>(VMDSM_PROGRAM_PATH));
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    ::execv(VMDSM_PROGRAM_PATH, argv.data());
    ::_exit(127);
}

ProgramResult runProgram(const std::vector<std::string>& args, std::chrono::seconds timeout,
                         const std::string& logPath,
                         const std::function<void(pid_t)>& whileRunning) {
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
    r.output += readFile(logPath);
    return r;
}

void interruptWhen(pid_t pid, const std::function<bool()>& ready, std::chrono::seconds timeout,
                   std::chrono::milliseconds every) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < deadline && !ready())
        std::this_thread::sleep_for(every);
    kill(pid, SIGINT);
}

int freeLoopbackPort() {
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

int processesNaming(const std::string& tag) {
    int n = 0;
    for (const auto& e : fs::directory_iterator("/proc")) {
        std::ifstream cmd(e.path() / "cmdline");
        std::string s((std::istreambuf_iterator<char>(cmd)), std::istreambuf_iterator<char>());
        if (s.find(tag) != std::string::npos) ++n;
    }
    return n;
}

int waitForNoProcessNaming(const std::string& tag, std::chrono::seconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    int n = processesNaming(tag);
    while (n > 0 && std::chrono::steady_clock::now() < deadline) {
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
        n = processesNaming(tag);
    }
    return n;
}

SharedMemorySnapshot snapshotSharedMemory() {
    SharedMemorySnapshot s;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator("/dev/shm", ec)) {
        std::string name = e.path().filename().string();
        if (name.find("vmdsm") != std::string::npos) s.names.insert(std::move(name));
    }
    return s;
}

std::vector<std::string> sharedMemoryAddedSince(const SharedMemorySnapshot& before,
                                                const SharedMemorySnapshot& now) {
    std::vector<std::string> added;
    std::set_difference(now.names.begin(), now.names.end(), before.names.begin(),
                        before.names.end(), std::back_inserter(added));
    return added;
}

void expectNoProcessOrSharedMemoryLeft(const std::string& tag, const SharedMemorySnapshot& before) {
    EXPECT_EQ(waitForNoProcessNaming(tag, std::chrono::seconds(10)), 0)
        << "processes left after Ctrl-C";
    for (const auto& name : sharedMemoryAddedSince(before, snapshotSharedMemory()))
        ADD_FAILURE() << "left in /dev/shm: " << name;
}

}  // namespace vmdsm::testutil
