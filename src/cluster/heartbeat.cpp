#include "cluster/heartbeat.h"

#include <pthread.h>

namespace vmdsm::cluster {

void Heartbeat::start() {
    if (thread_.joinable()) return;
    thread_ = std::thread([this] { run(); });
    pthread_setname_np(thread_.native_handle(), "vmdsm-alive");
}

void Heartbeat::stop() {
    {
        std::lock_guard lk(mu_);
        stop_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
}

void Heartbeat::run() noexcept {
    std::unique_lock lk(mu_);
    while (!stop_) {
        lk.unlock();
        beat_();  // not under mu_: stop() must never wait for a send
        lk.lock();
        cv_.wait_for(lk, period_, [&] { return stop_; });
    }
}

}  // namespace vmdsm::cluster
