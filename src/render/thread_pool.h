// RenderThreadPool: the long-lived render threads of one process. Owns its threads from start()
// to stop(); each is named "<name>-<i>" (visible in top/gdb). A frame is handed to every thread
// with runOnAll(job): each thread runs job(threadIndex) once (renderFrame's job pulls tiles from
// a shared counter until none is left: dynamic assignment) and runOnAll returns when all are
// done.
//
// Threads: start/stop/runOnAll from one owner thread (the frame owner), never from a pool thread.
// Between frames the threads sleep on a condition variable; stop() sets the stop flag under the
// lock and notifies it (the wake for shutdown), so a stop never waits for more than the frame in
// flight. Jobs must not throw; if one does, the exception is caught on the pool thread and
// runOnAll returns it as an error (no exception crosses a thread). State shared with the threads
// is guarded by mu_.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "volume/result.h"

namespace vmdsm::render {

class RenderThreadPool {
public:
    static constexpr unsigned kMaxThreads = 256;

    explicit RenderThreadPool(std::string name = "render");
    ~RenderThreadPool();  // stop()
    RenderThreadPool(const RenderThreadPool&) = delete;
    RenderThreadPool& operator=(const RenderThreadPool&) = delete;

    // Starts `threads` threads (1..kMaxThreads). Fails if already running.
    Status start(unsigned threads);
    // Joins every thread; idempotent. Waits for the job in flight, if any, to finish.
    void stop();
    bool running() const { return !threads_.empty(); }
    unsigned size() const { return unsigned(threads_.size()); }
    const std::string& name() const { return name_; }

    // Runs job(i) on thread i for every i in [0, size()) and waits for all of them.
    Status runOnAll(const std::function<void(unsigned thread)>& job);

private:
    // `seen`: the generation at start(); the thread runs the jobs of every later one.
    void loop(unsigned index, uint64_t seen) noexcept;

    std::string name_;
    std::vector<std::thread> threads_;
    std::mutex mu_;
    std::condition_variable wake_;  // a new generation or stop
    std::condition_variable done_;  // pending_ reached 0
    // Guarded by mu_.
    uint64_t generation_ = 0;
    bool stopping_ = false;
    unsigned pending_ = 0;
    const std::function<void(unsigned)>* job_ = nullptr;
    std::string error_;
};

}  // namespace vmdsm::render
