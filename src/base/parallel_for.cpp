#include "base/parallel_for.h"

#include <pthread.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <exception>
#include <mutex>
#include <optional>
#include <system_error>
#include <thread>
#include <vector>

namespace vmdsm::base {

std::string workerThreadName(std::string_view prefix, unsigned worker) {
    char tail[16];
    const int t = std::snprintf(tail, sizeof tail, "-%u", worker);
    // The kernel keeps 15 bytes: keep the worker number, shorten the prefix.
    std::string name(prefix.substr(0, 15 - std::min<size_t>(size_t(t), 15)));
    name.append(tail, size_t(t));
    return name;
}

unsigned parallelWorkers(uint64_t n, unsigned threads) {
    unsigned t = threads ? threads : std::thread::hardware_concurrency();
    t = std::max(1u, t);
    if (n < t) t = unsigned(std::max<uint64_t>(n, 1));
    return t;
}

std::string currentThreadName() {
    char buf[32] = {};
    if (::pthread_getname_np(::pthread_self(), buf, sizeof buf) != 0) return "";
    return buf;
}

Status parallelForStatus(uint64_t n, const ParallelForOptions& options,
                         const std::function<Status(unsigned worker, uint64_t i)>& body) {
    if (n == 0) {
        if (options.progress) options.progress(0, 0);
        return {};
    }
    const unsigned workers = parallelWorkers(n, options.threads);
    std::atomic<uint64_t> next{0}, done{0};
    std::atomic<bool> stop{false};
    std::mutex errorMu;
    std::optional<Error> firstError;  // guarded by errorMu

    auto record = [&](Error e) {
        std::lock_guard<std::mutex> lock(errorMu);
        if (!firstError) firstError = std::move(e);
        stop.store(true, std::memory_order_relaxed);
    };
    auto work = [&](unsigned w) noexcept {
        try {
            while (!stop.load(std::memory_order_relaxed)) {
                const uint64_t i = next.fetch_add(1, std::memory_order_relaxed);
                if (i >= n) break;
                Status st = body(w, i);
                if (!st.ok()) {
                    record(st.error());
                    break;
                }
                done.fetch_add(1, std::memory_order_relaxed);
            }
        } catch (const std::exception& e) {
            record(fail(options.name, " worker ", w, ": ", e.what()));
        } catch (...) {
            record(fail(options.name, " worker ", w, ": unknown exception"));
        }
    };

    const bool callerWorks = !options.progress;
    std::vector<std::thread> pool;
    pool.reserve(workers);
    for (unsigned w = callerWorks ? 1 : 0; w < workers; ++w) {
        try {
            pool.emplace_back([&, w] {
                ::pthread_setname_np(::pthread_self(), workerThreadName(options.name, w).c_str());
                work(w);
            });
        } catch (const std::system_error&) {
            // No thread to be had: the ones started (and the caller) do the work.
            if (pool.empty() && !callerWorks) {
                work(0);
                break;
            }
            break;
        }
    }
    if (callerWorks) {
        work(0);
    } else {
        while (done.load() < n && !stop.load()) {
            options.progress(done.load(), n);
            std::this_thread::sleep_for(std::chrono::milliseconds(100));
        }
    }
    for (auto& t : pool) t.join();
    if (firstError) return *firstError;
    if (options.progress) options.progress(n, n);
    return {};
}

}  // namespace vmdsm::base
