// ThreadGroup: a few named threads started together and joined together, for pools whose
// threads each run one long loop (the bricker's slab workers) rather than a range of indices
// (use parallelFor for that).
//
// Threads are named "<name>-<i>" (base/parallel_for.h, workerThreadName). No exception crosses a
// thread: one thrown by a thread's function is caught there and becomes join()'s Status, as does
// the first failed Status a function returns.
//
// Thread safety: start, join and the destructor are for the owning thread only; the functions
// run concurrently and must synchronise what they share themselves.
#pragma once

#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "base/result.h"

namespace vmdsm::base {

class ThreadGroup {
public:
    explicit ThreadGroup(std::string name) : name_(std::move(name)) {}
    ~ThreadGroup() { (void)join(); }
    ThreadGroup(const ThreadGroup&) = delete;
    ThreadGroup& operator=(const ThreadGroup&) = delete;

    // Starts `count` threads running fn(i), i in [0, count). If the kernel refuses a thread, the
    // ones already started keep running (join them) and the error is returned, code kUnavailable.
    Status start(unsigned count, std::function<Status(unsigned)> fn);
    // Waits for every thread started; the first failure, or Ok. Safe to call twice.
    Status join();
    size_t size() const { return threads_.size(); }

private:
    std::string name_;
    std::function<Status(unsigned)> fn_;
    std::vector<std::thread> threads_;
    std::mutex mu_;
    std::optional<Error> error_;  // guarded by mu_
};

}  // namespace vmdsm::base
