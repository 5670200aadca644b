// The built-in local launcher behind `vmdsm launch --nodes N -- SUBCOMMAND …` (bootstrap.h (a)).
//
// runLocalCluster() starts N copies of `program` (default: this executable, /proc/self/exe) on
// this machine with `args`, and gives child r the environment of bootstrap.h: VMDSM_RANK=r,
// VMDSM_SIZE=N, VMDSM_COORDINATOR=host:port of a listening socket the launcher bound to an
// ephemeral port on `listenHost` and hands to rank 0 as VMDSM_LISTEN_FD, and VMDSM_SECRET_FD, an
// inherited memfd holding the secret (from `secretFile`, else 32 fresh random bytes). The secret
// never appears in argv or in the environment; no file is left behind.
//
// Each child's stdout and stderr are piped back and written line by line with a "[r] " prefix
// (to our stdout and stderr respectively). SIGINT, SIGTERM and SIGHUP received by the launcher
// are forwarded to every child; children also get SIGTERM if the launcher dies
// (PR_SET_PDEATHSIG). When a child fails (non-zero exit or a signal) the others get SIGTERM,
// then SIGKILL after `killGrace`. `timeout` (if non-zero) bounds the whole run the same way.
// Once rank 0 (the supervisor) has exited, a rank that is still *stopped* (SIGSTOP, state T)
// `killGrace` later is killed (SIGKILL): the supervisor gave up on it as hung, and nothing else
// would ever end it, so the launcher would wait for ever. It counts as failed (keepGoing: the
// status is still rank 0's). Ranks that run on are left alone, as before.
//
// Returns the status to exit with: 0 if every child exited 0; otherwise the first failing
// child's exit code (128+signal if it died of a signal), or 128+signal if we were interrupted,
// or 124 on timeout. An error means nothing could be started.
//
// Call from the main thread of a process with no other threads that care about SIGCHLD/SIGINT:
// the launcher blocks those signals while it runs and restores the mask afterwards.
#pragma once

#include <chrono>
#include <string>
#include <vector>

#include "base/result.h"

namespace vmdsm::net {

struct LaunchOptions {
    int nodes = 2;
    std::string program;  // empty: /proc/self/exe
    std::vector<std::string> args;  // argv[1..] of every child
    std::string listenHost = "127.0.0.1";
    std::string secretFile;  // empty: generate
    bool prefixOutput = true;
    std::chrono::milliseconds killGrace{3000};
    std::chrono::milliseconds timeout{0};  // 0: none
    // Added for the cluster's fault tolerance: a rank other than 0 that fails does not
    // stop the others (the supervisor re-issues its tiles); the exit status is then rank 0's.
    bool keepGoing = false;
};

Result<int> runLocalCluster(const LaunchOptions& options);

}  // namespace vmdsm::net
