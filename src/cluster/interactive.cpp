#include "cluster/interactive.h"

namespace vmdsm::cluster {

Result<FeedVolume> InteractiveFeed::waitStarted(std::chrono::milliseconds timeout) {
    std::unique_lock lk(mu_);
    if (!cv_.wait_for(lk, timeout, [&] { return volume_ || ended_ || closed_; }))
        return fail("the cluster did not start within ", timeout.count(), " ms");
    if (volume_) return *volume_;
    if (ended_ && !ended_->ok()) return fail("the cluster run ended: ", ended_->message());
    return fail("the cluster run ended before it started");
}

Result<std::optional<FrameDone>> InteractiveFeed::render(FrameJob job,
                                                         const std::atomic<bool>& cancel) {
    std::unique_lock frameLock(frameMutex_, std::defer_lock);
    while (!frameLock.try_lock_for(std::chrono::milliseconds(5)))
        if (cancel.load()) return std::optional<FrameDone>{};
    std::unique_lock lk(mu_);
    auto over = [&]() -> Result<std::optional<FrameDone>> {
        if (ended_ && !ended_->ok()) return fail("cluster: ", ended_->message());
        return fail("cluster: the run is over");
    };
    if (ended_ || closed_) return over();
    if (cancel.load()) return std::optional<FrameDone>{};
    cancel_.store(false);
    job.cancel = &cancel_;
    job.frame.index = int(++index_);
    pending_ = std::move(job);
    result_.reset();
    cv_.notify_all();
    // Wait for the loop's done(); pass the caller's cancel on. The loop always answers a job it
    // took (cancelled ones promptly), so once it is taken we wait for the answer.
    while (!result_) {
        if (ended_ && !inFlight_) {
            pending_.reset();
            return over();
        }
        if (cancel.load()) {
            cancel_.store(true);
            if (pending_) {  // not taken yet: withdraw it
                pending_.reset();
                return std::optional<FrameDone>{};
            }
        }
        cv_.wait_for(lk, std::chrono::milliseconds(5));
    }
    FrameDone d = std::move(*result_);
    result_.reset();
    if (d.cancelled) return std::optional<FrameDone>{};
    if (!d.status) return d.status.error();
    return std::optional<FrameDone>(std::move(d));
}

void InteractiveFeed::close() {
    {
        std::lock_guard lk(mu_);
        closed_ = true;
        cancel_.store(true);
    }
    cv_.notify_all();
}

bool InteractiveFeed::closed() const {
    std::lock_guard lk(mu_);
    return closed_;
}

std::optional<Status> InteractiveFeed::runEnded() const {
    std::lock_guard lk(mu_);
    return ended_;
}

void InteractiveFeed::started(const FeedVolume& v) {
    {
        std::lock_guard lk(mu_);
        volume_ = v;
    }
    cv_.notify_all();
}

std::optional<FrameJob> InteractiveFeed::next() {
    std::unique_lock lk(mu_);
    cv_.wait(lk, [&] { return closed_ || pending_.has_value(); });
    if (closed_) {
        pending_.reset();
        return std::nullopt;
    }
    // Swapped out rather than moved into a local: GCC 12 misreads the moved-from optional's
    // payload as maybe-uninitialized (-Werror) once FrameLook holds a shared_ptr.
    std::optional<FrameJob> j;
    j.swap(pending_);
    inFlight_ = true;
    return j;
}

void InteractiveFeed::done(FrameDone&& d) {
    {
        std::lock_guard lk(mu_);
        inFlight_ = false;
        result_ = std::move(d);
    }
    cv_.notify_all();
}

void InteractiveFeed::ended(const Status& s) {
    {
        std::lock_guard lk(mu_);
        ended_ = s;
        inFlight_ = false;
    }
    cv_.notify_all();
}

}  // namespace vmdsm::cluster
