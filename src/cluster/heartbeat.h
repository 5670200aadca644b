// Heartbeat: a worker's "still here" (msg::kAlive) to the supervisor, every `period`, from a
// thread of its own ("vmdsm-alive"). It tells a stopped or silent worker (SIGSTOP, its machine
// gone quiet) from a busy one: the worker's main thread may be inside a timestep change for
// as long as regenerating its bricks takes, and its render threads inside a long task, while
// this thread still beats; a stopped process stops every thread, this one too
// (docs/reliability.md "A hung worker").
//
// Owns the thread. start() once, stop() from the owner (idempotent, the destructor calls it):
// it wakes the thread and joins it. `beat` runs on the heartbeat thread only; it must not block
// (a send that waits for nothing: a beat that does not fit is skipped) and must stay valid
// until stop() returns.
#pragma once

#include <chrono>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>

namespace vmdsm::cluster {

class Heartbeat {
public:
    Heartbeat(std::chrono::milliseconds period, std::function<void()> beat)
        : period_(period), beat_(std::move(beat)) {}
    ~Heartbeat() { stop(); }
    Heartbeat(const Heartbeat&) = delete;
    Heartbeat& operator=(const Heartbeat&) = delete;

    void start();
    void stop();

private:
    void run() noexcept;

    const std::chrono::milliseconds period_;
    const std::function<void()> beat_;
    std::mutex mu_;
    std::condition_variable cv_;  // the wake for stop()
    bool stop_ = false;           // guarded by mu_
    std::thread thread_;          // owner's thread only
};

}  // namespace vmdsm::cluster
