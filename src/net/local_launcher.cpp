#include "net/local_launcher.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/signalfd.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "base/errno_text.h"
#include "net/bootstrap.h"
#include "net/socket.h"

extern char** environ;

namespace vmdsm::net {

namespace {

using Clock = std::chrono::steady_clock;

using base::errnoText;

// Concatenation through append (GCC 12 warns falsely on chains of operator+ at -O3).
template <typename... Parts>
std::string cat(Parts&&... parts) {
    std::string s;
    ((s += toStringPart(std::forward<Parts>(parts))), ...);
    return s;
}

void writeAllFd(int fd, const char* p, size_t n) {
    while (n > 0) {
        ssize_t w = ::write(fd, p, n);
        if (w < 0) {
            if (errno == EINTR) continue;
            return;
        }
        p += w;
        n -= size_t(w);
    }
}

struct Stream {
    int fd = -1;       // read end, -1 once closed
    int target = 1;    // our stdout or stderr
    std::string partial;
};

struct Child {
    pid_t pid = -1;
    bool running = false;
    bool killedStopped = false;  // killed because it stayed stopped after rank 0 ended
    int status = 0;
    Stream out, err;
};

// True when the process is stopped (state T in /proc/PID/stat: SIGSTOP, SIGTSTP, …).
bool isStopped(pid_t pid) {
    char path[64];
    std::snprintf(path, sizeof path, "/proc/%d/stat", int(pid));
    Fd fd(::open(path, O_RDONLY | O_CLOEXEC));
    if (!fd) return false;
    char buf[512];
    ssize_t n = ::read(fd.get(), buf, sizeof buf - 1);
    if (n <= 0) return false;
    buf[n] = 0;
    const char* paren = std::strrchr(buf, ')');  // the command name may hold spaces
    return paren && paren[1] == ' ' && paren[2] == 'T';
}

// Writes complete lines of `data` with the rank prefix; keeps a partial last line (flushed when
// it grows past 64 KiB or at EOF).
void emit(Stream& s, int rank, bool prefix, const char* data, size_t n, bool eof) {
    s.partial.append(data, n);
    std::string tag;
    if (prefix) {
        tag.append("[").append(std::to_string(rank)).append("] ");
    }
    size_t start = 0;
    for (;;) {
        size_t nl = s.partial.find('\n', start);
        if (nl == std::string::npos) break;
        std::string line = tag;
        line.append(s.partial, start, nl + 1 - start);
        writeAllFd(s.target, line.data(), line.size());
        start = nl + 1;
    }
    s.partial.erase(0, start);
    if ((eof && !s.partial.empty()) || s.partial.size() > 65536) {
        std::string line = tag;
        line.append(s.partial).append("\n");
        writeAllFd(s.target, line.data(), line.size());
        s.partial.clear();
    }
}

int statusCode(int status) {
    if (WIFEXITED(status)) return WEXITSTATUS(status);
    if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
    return 1;
}

std::string describeStatus(int status) {
    std::string s;
    if (WIFEXITED(status)) return s.append("exited with status ").append(std::to_string(WEXITSTATUS(status)));
    if (WIFSIGNALED(status)) return s.append("died of signal ").append(::strsignal(WTERMSIG(status)));
    return "ended";
}

void say(const std::string& s) {
    std::string line("vmdsm launch: ");
    line.append(s).append("\n");
    writeAllFd(2, line.data(), line.size());
}

}  // namespace

Result<int> runLocalCluster(const LaunchOptions& o) {
    if (o.nodes < 1 || o.nodes > 1024) return fail("--nodes ", o.nodes, " is outside 1..1024");
    if (o.args.empty()) return fail("nothing to launch: give a subcommand after --");
    std::string program = o.program;
    if (program.empty()) {
        char buf[4096];
        ssize_t n = ::readlink("/proc/self/exe", buf, sizeof buf - 1);
        if (n <= 0) return fail("readlink /proc/self/exe: ", errnoText(errno));
        program.assign(buf, size_t(n));
    }

    // The secret travels in an inherited memfd: never in argv, the environment or a file.
    std::vector<uint8_t> secret;
    if (!o.secretFile.empty()) {
        auto s = readSecretFile(o.secretFile);
        if (!s) return s.error();
        secret = std::move(*s);
    } else {
        auto s = generateSecret(32);
        if (!s) return s.error();
        secret = std::move(*s);
    }
    Fd secretFd(::memfd_create("vmdsm-secret", MFD_CLOEXEC));
    if (!secretFd) return fail("memfd_create: ", errnoText(errno));
    if (::write(secretFd.get(), secret.data(), secret.size()) != ssize_t(secret.size()))
        return fail("writing the secret to its memfd: ", errnoText(errno));

    // Rank 0's listening socket, bound here so its ephemeral port is known before anyone starts.
    auto listener = listenOn(HostPort{o.listenHost, 0});
    if (!listener) return listener.error();
    auto bound = localAddress(listener->get());
    if (!bound) return bound.error();
    HostPort coordinator = *bound;
    if (isWildcardHost(o.listenHost)) coordinator.host = "127.0.0.1";

    sigset_t mask, oldMask;
    sigemptyset(&mask);
    sigaddset(&mask, SIGINT);
    sigaddset(&mask, SIGTERM);
    sigaddset(&mask, SIGHUP);
    sigaddset(&mask, SIGCHLD);
    if (::pthread_sigmask(SIG_BLOCK, &mask, &oldMask) != 0) return fail("blocking signals");
    struct RestoreMask {
        sigset_t m;
        ~RestoreMask() { ::pthread_sigmask(SIG_SETMASK, &m, nullptr); }
    } restore{oldMask};
    Fd sigFd(::signalfd(-1, &mask, SFD_CLOEXEC | SFD_NONBLOCK));
    if (!sigFd) return fail("signalfd: ", errnoText(errno));

    // Environment of every child: ours minus VMDSM_* bootstrap variables, plus the new ones.
    std::vector<std::string> baseEnv;
    for (char** e = environ; *e; ++e) {
        std::string_view v(*e);
        if (v.starts_with("VMDSM_RANK=") || v.starts_with("VMDSM_SIZE=") ||
            v.starts_with("VMDSM_COORDINATOR=") || v.starts_with("VMDSM_LISTEN_") ||
            v.starts_with("VMDSM_SECRET_"))
            continue;
        baseEnv.emplace_back(v);
    }

    std::vector<Child> children(size_t(o.nodes));
    const pid_t self = ::getpid();
    for (int r = 0; r < o.nodes; ++r) {
        int outPipe[2], errPipe[2];
        if (::pipe2(outPipe, O_CLOEXEC) != 0 || ::pipe2(errPipe, O_CLOEXEC) != 0)
            return fail("pipe: ", errnoText(errno));
        std::vector<std::string> env = baseEnv;
        env.push_back(cat(env_name::kRank, "=", r));
        env.push_back(cat(env_name::kSize, "=", o.nodes));
        env.push_back(cat(env_name::kCoordinator, "=", coordinator.toString()));
        env.push_back(cat(env_name::kListenHost, "=", o.listenHost));
        env.push_back(cat(env_name::kSecretFd, "=", secretFd.get()));
        if (r == 0) env.push_back(cat(env_name::kListenFd, "=", listener->get()));
        std::vector<char*> envp;
        for (auto& e : env) envp.push_back(e.data());
        envp.push_back(nullptr);
        std::vector<std::string> argvStore;
        argvStore.push_back(program);
        for (const auto& a : o.args) argvStore.push_back(a);
        std::vector<char*> argv;
        for (auto& a : argvStore) argv.push_back(a.data());
        argv.push_back(nullptr);

        pid_t pid = ::fork();
        if (pid < 0) return fail("fork: ", errnoText(errno));
        if (pid == 0) {
            // Child: only async-signal-safe calls from here to exec.
            ::prctl(PR_SET_PDEATHSIG, SIGTERM);
            if (::getppid() != self) ::_exit(1);
            ::dup2(outPipe[1], 1);
            ::dup2(errPipe[1], 2);
            ::fcntl(secretFd.get(), F_SETFD, 0);
            if (r == 0) ::fcntl(listener->get(), F_SETFD, 0);
            ::pthread_sigmask(SIG_SETMASK, &oldMask, nullptr);
            ::execve(program.c_str(), argv.data(), envp.data());
            const char msg[] = "vmdsm launch: exec failed\n";
            ssize_t ignored = ::write(2, msg, sizeof msg - 1);
            (void)ignored;
            ::_exit(127);
        }
        ::close(outPipe[1]);
        ::close(errPipe[1]);
        Child& c = children[size_t(r)];
        c.pid = pid;
        c.running = true;
        c.out = Stream{outPipe[0], 1, {}};
        c.err = Stream{errPipe[0], 2, {}};
    }
    listener->reset();
    secretFd.reset();

    const auto start = Clock::now();
    std::optional<Clock::time_point> killAt;  // SIGKILL stragglers after this
    std::optional<Clock::time_point> allExitedAt;
    std::optional<Clock::time_point> rank0ExitedAt;  // while others still run
    int firstFailure = -1, firstFailureCode = 0, interruptedBy = 0;
    bool timedOut = false;
    auto signalAll = [&](int sig) {
        for (auto& c : children)
            if (c.running) ::kill(c.pid, sig);
    };
    auto beginStop = [&](int sig) {
        signalAll(sig);
        if (!killAt) killAt = Clock::now() + o.killGrace;
    };

    for (;;) {
        bool anyRunning = false, anyOpen = false;
        for (auto& c : children) {
            anyRunning |= c.running;
            anyOpen |= c.out.fd >= 0 || c.err.fd >= 0;
        }
        if (!anyRunning) {
            if (!allExitedAt) allExitedAt = Clock::now();
            // Grandchildren may hold the pipes; do not wait for them long.
            if (!anyOpen || Clock::now() - *allExitedAt > std::chrono::milliseconds(1000)) break;
        }
        std::vector<pollfd> fds;
        std::vector<Stream*> streams;
        fds.push_back({sigFd.get(), POLLIN, 0});
        streams.push_back(nullptr);
        for (auto& c : children)
            for (Stream* s : {&c.out, &c.err})
                if (s->fd >= 0) {
                    fds.push_back({s->fd, POLLIN, 0});
                    streams.push_back(s);
                }
        int waitMs = 200;
        ::poll(fds.data(), fds.size(), waitMs);
        auto now = Clock::now();
        for (size_t i = 1; i < fds.size(); ++i) {
            if (!(fds[i].revents & (POLLIN | POLLHUP | POLLERR))) continue;
            Stream& s = *streams[i];
            int rank = 0;
            for (int r = 0; r < o.nodes; ++r)
                if (&children[size_t(r)].out == &s || &children[size_t(r)].err == &s) rank = r;
            char buf[16384];
            ssize_t n = ::read(s.fd, buf, sizeof buf);
            if (n > 0) {
                emit(s, rank, o.prefixOutput, buf, size_t(n), false);
            } else if (n == 0 || (errno != EINTR && errno != EAGAIN)) {
                emit(s, rank, o.prefixOutput, "", 0, true);
                ::close(s.fd);
                s.fd = -1;
            }
        }
        signalfd_siginfo si;
        while (::read(sigFd.get(), &si, sizeof si) == ssize_t(sizeof si)) {
            int sig = int(si.ssi_signo);
            if (sig == SIGCHLD) continue;  // reaped below
            if (!interruptedBy) {
                interruptedBy = sig;
                say(cat("got ", ::strsignal(sig), "; stopping all ranks"));
            }
            beginStop(sig);
        }
        for (;;) {
            int status = 0;
            pid_t pid = ::waitpid(-1, &status, WNOHANG);
            if (pid <= 0) break;
            for (int r = 0; r < o.nodes; ++r) {
                Child& c = children[size_t(r)];
                if (c.pid != pid || !c.running) continue;
                c.running = false;
                c.status = status;
                bool failed = statusCode(status) != 0;
                if (failed && o.keepGoing && r != 0 && !interruptedBy && !killAt) {
                    say(cat("rank ", r, " ", describeStatus(status), "; the others keep going"));
                } else if (failed && firstFailure < 0 && !interruptedBy && !killAt) {
                    firstFailure = r;
                    firstFailureCode = statusCode(status);
                    say(cat("rank ", r, " ", describeStatus(status), "; stopping the others"));
                    beginStop(SIGTERM);
                }
            }
        }
        if (!children[0].running && !killAt) {
            if (!rank0ExitedAt) rank0ExitedAt = now;
            if (now - *rank0ExitedAt > o.killGrace)
                for (int r = 1; r < o.nodes; ++r) {
                    Child& c = children[size_t(r)];
                    if (c.running && !c.killedStopped && isStopped(c.pid)) {
                        c.killedStopped = true;
                        say(cat("rank ", r, " is stopped and rank 0 has ended; killing it"));
                        ::kill(c.pid, SIGKILL);
                    }
                }
        }
        if (o.timeout.count() > 0 && !timedOut && now - start > o.timeout) {
            timedOut = true;
            say(cat("timed out after ", int64_t(o.timeout.count()), " ms; stopping all ranks"));
            beginStop(SIGTERM);
        }
        if (killAt && now >= *killAt) {
            bool any = false;
            for (auto& c : children) any |= c.running;
            if (any) {
                say("killing ranks still running after the grace period");
                signalAll(SIGKILL);
            }
            killAt = now + std::chrono::hours(1);
        }
    }
    for (auto& c : children)
        for (Stream* s : {&c.out, &c.err})
            if (s->fd >= 0) {
                ::close(s->fd);
                s->fd = -1;
            }
    if (firstFailure >= 0) return firstFailureCode;
    if (interruptedBy) return 128 + interruptedBy;
    if (timedOut) return 124;
    if (o.keepGoing) return statusCode(children[0].status);
    for (auto& c : children)
        if (statusCode(c.status) != 0) return statusCode(c.status);
    return 0;
}

}  // namespace vmdsm::net
