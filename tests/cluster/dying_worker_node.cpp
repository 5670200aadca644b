// A test program for the lost-worker tests (tests/cluster): the `launch` and `session`
// subcommands of vmdsm, the same code (the vmdsm_app library), with two flags of its own on
// `session`, --test-die-rank R and --test-die-after-tiles N: worker rank R exits abruptly
// (_exit, no goodbye, as a crashed node would) once it has rendered N tiles. It reaches the run
// through app::setRunOptionsSeam and RunOptions::workerTick; the vmdsm program sets neither, so
// it has no such flags. --test-hang instead stops that worker (SIGSTOP: alive and connected,
// making no progress, a hung node) at the same point. --test-hang-in-timestep stops it instead
// at the start of its first timestep change (its main thread inside the phase), and
// --test-slow-timestep-ms N keeps it busy there for N ms in every timestep change (a healthy
// worker slow to regenerate). Run as `dying_worker_node launch --nodes K -- session ...
// --test-die-rank R ...`, the launcher starts this program again for every rank.
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <thread>

#include <CLI/CLI.hpp>

#include "app/cluster_cli.h"
#include "app/commands.h"

int main(int argc, char** argv) {
    CLI::App app{"vmdsm launch and session with a worker that dies on purpose (tests only)"};
    app.require_subcommand(1);
    int exitCode = 0;
    vmdsm::app::addLaunchCommand(app, exitCode);
    vmdsm::app::addSessionCommand(app, exitCode);
    int dieRank = -1;
    uint64_t dieAfterTiles = 0;
    bool hang = false;
    CLI::App* session = app.get_subcommand("session");
    session->add_option("--test-die-rank", dieRank, "This worker rank exits abruptly ...");
    session->add_option("--test-die-after-tiles", dieAfterTiles, "... once it rendered N tiles");
    session->add_flag("--test-hang", hang, "... stops itself (SIGSTOP) instead of exiting");
    bool hangInTimestep = false;
    int slowTimestepMs = 0;
    session->add_flag("--test-hang-in-timestep", hangInTimestep,
                      "... stops itself (SIGSTOP) at the start of its first timestep change");
    session->add_option("--test-slow-timestep-ms", slowTimestepMs,
                        "... sleeps this long at the start of every timestep change");
    vmdsm::app::setRunOptionsSeam([&](vmdsm::cluster::RunOptions& o) {
        if (dieRank < 0) return;
        if (hangInTimestep || slowTimestepMs > 0) {
            o.workerTimestep = [rank = dieRank, hangInTimestep, slowTimestepMs](int r, int t) {
                if (r != rank) return;
                if (hangInTimestep) {
                    std::fprintf(stderr, "vmdsm worker %d: hanging in the change to timestep %d "
                                 "on purpose (test hook)\n", r, t);
                    std::fflush(stderr);
                    ::raise(SIGSTOP);
                    return;
                }
                std::fprintf(stderr, "vmdsm worker %d: busy for %d ms in the change to timestep "
                             "%d on purpose (test hook)\n", r, slowTimestepMs, t);
                std::fflush(stderr);
                std::this_thread::sleep_for(std::chrono::milliseconds(slowTimestepMs));
            };
            return;
        }
        o.workerTick = [rank = dieRank, after = dieAfterTiles, hang](int r, uint64_t tiles) {
            if (r != rank || tiles < after) return;
            if (hang) {
                std::fprintf(stderr, "vmdsm worker %d: hanging on purpose (test hook)\n", r);
                std::fflush(stderr);
                ::raise(SIGSTOP);  // the launcher kills it (SIGKILL) once rank 0 has ended
                return;
            }
            std::fprintf(stderr, "vmdsm worker %d: dying on purpose (test hook)\n", r);
            std::fflush(stderr);
            _exit(3);
        };
    });
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "dying_worker_node: error: %s\n", e.what());
        return 1;
    }
    return exitCode;
}
