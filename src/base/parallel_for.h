// parallelFor: run body(worker, i) for every i in [0, n) on a few threads, handing out indices
// one at a time from a shared counter (dynamic scheduling: bricks and rows vary in cost).
//
// - Threads are named "<name>-<worker>" (pthread_setname_np, cut to the kernel's 15 bytes), so
//   top -H and gdb show what they are.
// - No exception crosses a thread: one thrown by `body` is caught on its worker and becomes the
//   returned Status, as does the first failed Status a body returns. After the first failure no
//   new index is handed out; the indices already running finish. The first error wins.
// - `worker` is in [0, threads): index per-thread scratch or partial sums with it.
// - Without a progress callback the calling thread is worker 0. With one, all workers are new
//   threads and the caller calls progress(done, n) about ten times a second until they finish,
//   then once with (n, n) if nothing failed.
//
// Which i runs on which worker, and in what order, is not fixed: bodies must write disjoint
// outputs (or per-worker ones) so that the result does not depend on the schedule.
//
// Thread safety: parallelFor may be called from any thread; it returns after every worker has
// been joined. `body` is called concurrently from several threads.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <type_traits>

#include "base/result.h"

namespace vmdsm::base {

struct ParallelForOptions {
    unsigned threads = 0;    // 0: std::thread::hardware_concurrency(); never more than n
    std::string name = "worker";  // thread name prefix, e.g. "brick"
    std::function<void(uint64_t done, uint64_t total)> progress;  // optional, caller's thread
};

// The number of workers parallelFor will use for n indices: threads (or the core count),
// clamped to [1, max(n, 1)]. Size per-worker arrays with it.
unsigned parallelWorkers(uint64_t n, unsigned threads);

Status parallelForStatus(uint64_t n, const ParallelForOptions& options,
                         const std::function<Status(unsigned worker, uint64_t i)>& body);

// `body` returns Status or void.
template <typename Body>
Status parallelFor(uint64_t n, const ParallelForOptions& options, Body&& body) {
    if constexpr (std::is_void_v<std::invoke_result_t<Body&, unsigned, uint64_t>>) {
        return parallelForStatus(n, options, [&](unsigned w, uint64_t i) -> Status {
            body(w, i);
            return {};
        });
    } else {
        return parallelForStatus(n, options, std::forward<Body>(body));
    }
}

// "<prefix>-<worker>", the prefix cut so the whole fits the kernel's 15 bytes.
std::string workerThreadName(std::string_view prefix, unsigned worker);

// The current thread's name as the kernel has it (for tests and logs); "" if unknown.
std::string currentThreadName();

}  // namespace vmdsm::base
