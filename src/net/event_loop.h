// EventLoop: the Communicator's event-loop thread ("vmdsm-net") and the io_uring ring it owns
// (communicator.h, "WHAT IT OWNS"). Like liburing's examples, every submission carries a
// user_data naming its connection and operation; the loop decodes each completion and hands it
// to its Client on its own. An eventfd, read by the ring, wakes the loop for shutdown and for
// sends other threads hand over (handOff): the loop then lets the Client drain those queues.
//
// WHAT IT OWNS. The ring, the wake eventfd, the loop thread, the hand-off list. The Client (the
// Communicator's core) owns the connections and decides everything else: what a completion
// means, when the loop must look at deadlines, when it ends.
//
// THREADS. openWake(), start(), join() and close() from the thread that joins or stops the
// Communicator, in that order. wake(), handOff(), wakeIfBefore() and onLoopThread() from any
// thread. The submission helpers (prep*) only on the loop thread, i.e. from Client callbacks.
// Client callbacks run on the loop thread, one at a time.
#pragma once

#include <sys/socket.h>

#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "base/thread_annotations.h"
#include "net/net_log.h"
#include "base/result.h"

struct io_uring;

namespace vmdsm::net {

// The operation of a submission, the low 8 bits of its user_data.
enum class LoopOp : uint8_t { kRecv = 1, kSend = 2, kWake = 3, kCancel = 4 };

// user_data of every submission: connection index << 8 | operation (liburing style).
inline uint64_t userData(uint32_t conn, LoopOp op) { return (uint64_t(conn) << 8) | uint64_t(op); }
inline uint32_t connOf(uint64_t ud) { return uint32_t(ud >> 8); }
inline LoopOp opOf(uint64_t ud) { return LoopOp(ud & 0xff); }

// Why io_uring cannot be used here (e.g. blocked by a container's seccomp filter), or "" when
// it can: sets up a small ring and runs one no-op through it. For tests that must skip.
std::string ioUringUnavailableReason();

class EventLoop {
public:
    using Clock = std::chrono::steady_clock;

    class Client {
    public:
        virtual ~Client() = default;
        // The ring exists; arm the first receives.
        virtual void onLoopStart() = 0;
        // The latest time the loop may sleep until (the next deadline, or sooner).
        virtual Clock::time_point nextWake(Clock::time_point now) = 0;
        // One completion of connection `conn` (kRecv or kSend).
        virtual void onCompletion(uint32_t conn, LoopOp op, int res) = 0;
        // `conn`'s send queue needs the loop (handed over by handOff()).
        virtual void onHandOff(uint32_t conn) = 0;
        // After each batch of completions and hand-offs; false ends the loop.
        virtual bool afterBatch() = 0;
    };

    explicit EventLoop(const NetLog& log);
    ~EventLoop();
    EventLoop(const EventLoop&) = delete;
    EventLoop& operator=(const EventLoop&) = delete;

    Status openWake();
    // Starts the loop thread, which creates the ring (it must be the thread that submits) and
    // runs. Returns once the ring exists, or its error (the thread has then ended).
    Status start(unsigned entries, std::chrono::microseconds spin, Client& client);
    // Wakes the loop and waits for its thread to end (the Client must be ending it).
    void join();
    // After join(): frees the ring and the eventfd.
    void close();

    bool onLoopThread() const { return loopId_.load(std::memory_order_relaxed) == std::this_thread::get_id(); }
    void wake();
    // Asks the loop to drain `conn`'s send queue (at once when called on the loop thread).
    void handOff(uint32_t conn);
    // Wakes the sleeping loop if it would look at deadlines only after `t`.
    void wakeIfBefore(Clock::time_point t);

    // ---- loop thread ----
    void prepRecv(uint32_t conn, int fd, std::span<std::byte> into);
    void prepSendmsg(uint32_t conn, int fd, const msghdr* msg);
    void prepCancelRecv(uint32_t conn);

private:
    void run(Client& client) noexcept;
    void armWake();

    const NetLog& log_;
    std::unique_ptr<io_uring> ring_;
    bool ringReady_ = false;
    std::chrono::microseconds spin_{0};
    int wakeFd_ = -1;
    uint64_t wakeBuf_ = 0;
    std::atomic<bool> wakePending_{false};
    std::atomic<int64_t> wakeAtNs_{INT64_MAX};  // when the sleeping loop will look at deadlines
    std::thread thread_;
    std::atomic<std::thread::id> loopId_{};
    base::Mutex handoffMu_;
    std::vector<uint32_t> handoff_ GUARDED_BY(handoffMu_);  // queues that need a loop send
    std::vector<uint32_t> toSend_;   // loop thread only: the same, found on the loop thread
};

}  // namespace vmdsm::net
