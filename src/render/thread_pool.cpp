#include "render/thread_pool.h"

#include <pthread.h>

#include <exception>

namespace vmdsm::render {

RenderThreadPool::RenderThreadPool(std::string name) : name_(std::move(name)) {}

RenderThreadPool::~RenderThreadPool() { stop(); }

Status RenderThreadPool::start(unsigned threads) {
    if (running()) return fail("render pool ", name_, ": already running");
    if (threads < 1 || threads > kMaxThreads)
        return fail("render pool ", name_, ": ", threads, " threads, must be 1..", kMaxThreads);
    uint64_t firstSeen = 0;
    {
        std::lock_guard<std::mutex> lock(mu_);
        stopping_ = false;
        pending_ = 0;
        job_ = nullptr;
        // generation_ survives a stop(): new threads must count from here, or a restarted pool's
        // threads would take the last frame's generation for a new job (with job_ null).
        firstSeen = generation_;
    }
    threads_.reserve(threads);
    for (unsigned i = 0; i < threads; ++i) {
        try {
            threads_.emplace_back([this, i, firstSeen] { loop(i, firstSeen); });
        } catch (const std::exception& e) {
            stop();
            return fail("render pool ", name_, ": cannot start thread ", i, ": ", e.what());
        }
        // Linux limits names to 15 characters.
        const std::string n = (name_ + "-" + std::to_string(i)).substr(0, 15);
        pthread_setname_np(threads_.back().native_handle(), n.c_str());
    }
    return Status::Ok();
}

void RenderThreadPool::stop() {
    if (threads_.empty()) return;
    {
        std::lock_guard<std::mutex> lock(mu_);
        stopping_ = true;
    }
    wake_.notify_all();
    for (std::thread& t : threads_) t.join();
    threads_.clear();
}

Status RenderThreadPool::runOnAll(const std::function<void(unsigned)>& job) {
    if (!running()) return fail("render pool ", name_, ": not running");
    std::unique_lock<std::mutex> lock(mu_);
    job_ = &job;
    error_.clear();
    pending_ = unsigned(threads_.size());
    ++generation_;
    wake_.notify_all();
    done_.wait(lock, [this] { return pending_ == 0; });
    job_ = nullptr;
    if (!error_.empty()) return fail("render pool ", name_, ": ", error_);
    return Status::Ok();
}

void RenderThreadPool::loop(unsigned index, uint64_t seen) noexcept {
    std::unique_lock<std::mutex> lock(mu_);
    while (true) {
        wake_.wait(lock, [&] { return stopping_ || generation_ != seen; });
        if (generation_ == seen) return;  // stopping, no job for us
        seen = generation_;
        const std::function<void(unsigned)>* job = job_;
        lock.unlock();
        std::string err;
        try {
            (*job)(index);
        } catch (const std::exception& e) {
            err = std::string("thread ") + std::to_string(index) + ": " + e.what();
        } catch (...) {
            err = "thread " + std::to_string(index) + ": unknown exception";
        }
        lock.lock();
        if (!err.empty() && error_.empty()) error_ = err;
        if (--pending_ == 0) done_.notify_all();
    }
}

}  // namespace vmdsm::render
