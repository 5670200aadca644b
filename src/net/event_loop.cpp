#include "net/event_loop.h"

#include <liburing.h>
#include <pthread.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <future>

#include "base/errno_text.h"

namespace vmdsm::net {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

namespace {

using base::errnoText;

io_uring_sqe* getSqe(io_uring* ring) {
    io_uring_sqe* s = io_uring_get_sqe(ring);
    while (!s) {
        io_uring_submit(ring);
        s = io_uring_get_sqe(ring);
    }
    return s;
}

}  // namespace

std::string ioUringUnavailableReason() {
    io_uring ring{};
    int rc = io_uring_queue_init(8, &ring, 0);
    if (rc < 0) return "io_uring_queue_init: " + errnoText(-rc);
    io_uring_sqe* s = io_uring_get_sqe(&ring);
    io_uring_prep_nop(s);
    io_uring_sqe_set_data64(s, 1);
    io_uring_cqe* cqe = nullptr;
    __kernel_timespec ts{1, 0};
    rc = io_uring_submit_and_wait_timeout(&ring, &cqe, 1, &ts, nullptr);
    std::string why;
    if (rc < 0)
        why = "io_uring submit of a no-op: " + errnoText(-rc);
    else if (!cqe || cqe->res < 0)
        why = "io_uring no-op did not complete" +
              (cqe ? ": " + errnoText(-cqe->res) : std::string(" within 1 s"));
    io_uring_queue_exit(&ring);
    return why;
}

EventLoop::EventLoop(const NetLog& log) : log_(log), ring_(std::make_unique<io_uring>()) {}

EventLoop::~EventLoop() {
    join();
    close();
}

Status EventLoop::openWake() {
    wakeFd_ = ::eventfd(0, EFD_CLOEXEC);
    if (wakeFd_ < 0) return fail("eventfd: ", errnoText(errno));
    return {};
}

Status EventLoop::start(unsigned entries, std::chrono::microseconds spin, Client& client) {
    spin_ = spin;
    std::promise<Status> ready;
    auto readyFuture = ready.get_future();
    thread_ = std::thread([this, &ready, &client, entries] {
        pthread_setname_np(pthread_self(), "vmdsm-net");
        loopId_.store(std::this_thread::get_id());
        // The ring is created on the thread that submits to it (IORING_SETUP_SINGLE_ISSUER);
        // DEFER_TASKRUN runs completions' work only when this thread waits, so nothing
        // interrupts it mid-handler. Older kernels fall back to a plain ring.
        io_uring_params p{};
        p.flags = IORING_SETUP_SINGLE_ISSUER | IORING_SETUP_COOP_TASKRUN;
        if (spin_.count() == 0) p.flags |= IORING_SETUP_DEFER_TASKRUN;
        int rc = io_uring_queue_init_params(entries, ring_.get(), &p);
        if (rc < 0) {
            io_uring_params plain{};
            rc = io_uring_queue_init_params(entries, ring_.get(), &plain);
        }
        if (rc < 0) {
            ready.set_value(fail("io_uring_queue_init: ", errnoText(-rc)));
            return;
        }
        ringReady_ = true;
        ready.set_value(Status{});
        run(client);
    });
    Status s = readyFuture.get();
    if (!s) thread_.join();
    return s;
}

void EventLoop::join() {
    if (thread_.joinable()) {
        wake();
        thread_.join();
    }
}

void EventLoop::close() {
    if (ringReady_) io_uring_queue_exit(ring_.get());
    ringReady_ = false;
    if (wakeFd_ >= 0) ::close(wakeFd_);
    wakeFd_ = -1;
}

void EventLoop::wake() {
    if (!wakePending_.exchange(true, std::memory_order_acq_rel)) {
        uint64_t one = 1;
        ssize_t ignored = ::write(wakeFd_, &one, sizeof one);
        (void)ignored;
    }
}

void EventLoop::handOff(uint32_t conn) {
    if (onLoopThread()) {
        toSend_.push_back(conn);
        return;
    }
    {
        base::MutexLock lk(handoffMu_);
        handoff_.push_back(conn);
    }
    wake();
}

void EventLoop::wakeIfBefore(Clock::time_point t) {
    // Rare: timeouts are usually equal, so deadlines only grow.
    if (t.time_since_epoch().count() < wakeAtNs_.load(std::memory_order_acquire)) wake();
}

void EventLoop::prepRecv(uint32_t conn, int fd, std::span<std::byte> into) {
    io_uring_sqe* s = getSqe(ring_.get());
    io_uring_prep_recv(s, fd, into.data(), into.size(), 0);
    io_uring_sqe_set_data64(s, userData(conn, LoopOp::kRecv));
}

void EventLoop::prepSendmsg(uint32_t conn, int fd, const msghdr* msg) {
    io_uring_sqe* s = getSqe(ring_.get());
    io_uring_prep_sendmsg(s, fd, msg, MSG_NOSIGNAL);
    io_uring_sqe_set_data64(s, userData(conn, LoopOp::kSend));
}

void EventLoop::prepCancelRecv(uint32_t conn) {
    io_uring_sqe* q = getSqe(ring_.get());
    io_uring_prep_cancel64(q, userData(conn, LoopOp::kRecv), 0);
    io_uring_sqe_set_data64(q, userData(conn, LoopOp::kCancel));
}

void EventLoop::armWake() {
    io_uring_sqe* s = getSqe(ring_.get());
    io_uring_prep_read(s, wakeFd_, &wakeBuf_, sizeof wakeBuf_, 0);
    io_uring_sqe_set_data64(s, userData(0, LoopOp::kWake));
}

void EventLoop::run(Client& client) noexcept {
    io_uring* ring = ring_.get();
    armWake();
    client.onLoopStart();
    for (;;) {
        // Sleep until a completion or the next deadline.
        auto now = Clock::now();
        Clock::time_point wakeAt = client.nextWake(now);
        wakeAtNs_.store(wakeAt.time_since_epoch().count(), std::memory_order_release);
        io_uring_cqe* cqe = nullptr;
        if (spin_.count() > 0) {
            auto until = now + spin_;
            io_uring_submit(ring);
            while (io_uring_peek_cqe(ring, &cqe) != 0 && Clock::now() < until) {
            }
        }
        if (!cqe) {
            auto left = std::chrono::duration_cast<std::chrono::nanoseconds>(wakeAt - now);
            if (left.count() < 0) left = std::chrono::nanoseconds(0);
            __kernel_timespec ts{left.count() / 1000000000, left.count() % 1000000000};
            int rc = io_uring_submit_and_wait_timeout(ring, &cqe, 1, &ts, nullptr);
            if (rc < 0 && rc != -ETIME && rc != -EINTR && rc != -EBUSY) {
                log_("io_uring wait failed: %s; stopping the event loop", std::strerror(-rc));
                break;
            }
        }
        // Each completion on its own, by its user_data.
        unsigned head, seen = 0;
        io_uring_for_each_cqe(ring, head, cqe) {
            ++seen;
            uint64_t ud = io_uring_cqe_get_data64(cqe);
            int res = cqe->res;
            switch (opOf(ud)) {
                case LoopOp::kRecv:
                case LoopOp::kSend:
                    client.onCompletion(connOf(ud), opOf(ud), res);
                    break;
                case LoopOp::kWake:
                    wakePending_.store(false, std::memory_order_release);
                    armWake();
                    break;
                case LoopOp::kCancel:
                    break;
            }
        }
        io_uring_cq_advance(ring, seen);

        // Sends handed over by other threads, then those found on this thread.
        {
            std::vector<uint32_t> list;
            {
                base::MutexLock lk(handoffMu_);
                list.swap(handoff_);
            }
            for (uint32_t i : list) client.onHandOff(i);
        }
        while (!toSend_.empty()) {
            std::vector<uint32_t> list;
            list.swap(toSend_);
            for (uint32_t i : list) client.onHandOff(i);
        }
        if (!client.afterBatch()) break;
    }
}

}  // namespace vmdsm::net
