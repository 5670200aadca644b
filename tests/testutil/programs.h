// Running programs from the tests: the built `vmdsm` program (its path fixed when the tests are
// configured) run through the shell with stdout and stderr in files, any program spawned in its
// own process group with a hard timeout, and the checks that a stopped run left no process or
// shared memory behind. Call from the test's thread.
#pragma once

#include <sys/types.h>

#include <chrono>
#include <functional>
#include <set>
#include <string>
#include <vector>

#include "testutil/files.h"

namespace vmdsm::testutil {

// The built `vmdsm` program's path; "" if it has not been built.
std::string vmdsmProgram();

// ---- `vmdsm` through the shell, output in files ----

struct RunResult {
    int status;  // the exit status; -1 when the program did not exit normally
    std::string out, err;
};

// Runs `vmdsm ARGS` through the shell, its stdout and stderr sent to files in `io` (so neither
// is a terminal).
RunResult runVmdsm(const TempDir& io, const std::string& args);
// The same with the output files in a directory of the test program's own, removed at its exit.
RunResult runVmdsm(const std::string& args);

// In a forked child: becomes `vmdsm ARGS` (exit status 127 if it cannot).
[[noreturn]] void execVmdsm(const std::vector<std::string>& args);

// ---- any program, spawned with a timeout ----

struct ProgramResult {
    int status = -1;  // exit code, or 128 + signal
    std::string output;
};

// Runs argv (argv[0] a path, or a name looked up in PATH) in its own process group, stdout and
// stderr into `logPath`; kills the group after `timeout`. `whileRunning` runs once it started.
ProgramResult runProgram(const std::vector<std::string>& args, std::chrono::seconds timeout,
                         const std::string& logPath,
                         const std::function<void(pid_t)>& whileRunning = {});

// Ctrl-C for a run started by runProgram (its whileRunning): waits up to `timeout` for
// `ready()` (polled every `every`), then sends SIGINT to `pid`.
void interruptWhen(pid_t pid, const std::function<bool()>& ready, std::chrono::seconds timeout,
                   std::chrono::milliseconds every);

// A loopback port that was free a moment ago (bound to port 0, then closed).
int freeLoopbackPort();

// Processes whose command line contains `tag` (a run's own marker, e.g. in a file name).
int processesNaming(const std::string& tag);
// Waits up to `timeout` for every process naming `tag` to be gone; returns how many remain.
int waitForNoProcessNaming(const std::string& tag, std::chrono::seconds timeout);
// The entries of /dev/shm whose name contains "vmdsm", taken before a run starts: what other
// processes (another test program, a fuzz run, a run killed earlier) left there is not this
// run's, so the check below compares against it.
struct SharedMemorySnapshot {
    std::set<std::string> names;
};
SharedMemorySnapshot snapshotSharedMemory();
// The names of `now` not in `before`, sorted.
std::vector<std::string> sharedMemoryAddedSince(const SharedMemorySnapshot& before,
                                                const SharedMemorySnapshot& now);
// After a run was stopped (Ctrl-C): within 10 s no process names `tag`, and nothing named vmdsm
// appeared in /dev/shm since `before` (the DSM uses anonymous memory and memfds only).
void expectNoProcessOrSharedMemoryLeft(const std::string& tag, const SharedMemorySnapshot& before);

}  // namespace vmdsm::testutil
