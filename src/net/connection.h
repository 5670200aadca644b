// Connection: one TCP connection of the Communicator (a mesh connection to a peer, or the server
// end of a peer's direct channel) with its send path (communicator.h, "SENDING").
//
// WHAT IT OWNS. The send queue of whole frames (bounded by `sendQueueBytes`) and the state that
// decides who may write to the socket; the receive side's FrameDecoder and the loop's
// bookkeeping of its operations in flight. It does not own the descriptor: the Communicator
// closes it (finalize, stop, a failed join), and stats counters live in SendCounters, shared by
// every connection of a Communicator.
//
// WHO WRITES. The socket belongs to at most one writer at a time: the event loop while it drains
// the queue (loopOwned) or one calling thread (directWriter). Anybody else appends a copy of its
// frame to the queue. A calling thread that finds the socket full mid-message keeps it and waits
// for space itself (poll, bounded by its deadline), writing straight from its buffers like a
// blocking send(); the loop thread never waits: what the socket does not take is queued.
//
// THREADS. send() from any thread (`onLoop` says whether it is the loop thread). The methods
// under "loop thread" and the public fields after them only on the event-loop thread (or, after
// the loop has ended, by the thread that stops the Communicator). A Connection never calls the
// loop itself: send() says when the loop must take the queue over (SendResult::handOff), and
// the caller hands it over. That keeps the send path testable on a socketpair(2) with no loop.
#pragma once

#include <sys/socket.h>
#include <sys/uio.h>

#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "base/thread_annotations.h"
#include "net/communicator.h"
#include "net/frame_decoder.h"
#include "net/wire.h"
#include "base/result.h"

namespace vmdsm::net {

// Counters of the send path, shared by all connections of a Communicator.
struct SendCounters {
    std::atomic<uint64_t> queueWaits{0};    // senders that waited for queue space
    std::atomic<uint64_t> bytesQueued{0};   // bytes copied into send queues
    std::atomic<uint64_t> sendsBlocked{0};  // senders that kept a full socket and polled
};

// The gather list of one frame: its encoded header, then the body's non-empty pieces; held
// inline up to 16 pieces (the common case: no allocation per send), on the heap beyond.
class FrameIovecs {
public:
    FrameIovecs(std::byte* header, Buffers body);
    FrameIovecs(const FrameIovecs&) = delete;
    FrameIovecs& operator=(const FrameIovecs&) = delete;
    iovec* data() { return iov_; }
    size_t size() const { return n_; }

private:
    static constexpr size_t kInline = 17;
    iovec inline_[kInline];
    std::vector<iovec> heap_;
    iovec* iov_ = inline_;
    size_t n_ = 1;
};

class Connection {
public:
    static constexpr size_t kMaxIov = 64;  // frames one loop sendmsg covers at most

    // fd: a connected stream socket, not owned. table: the receive side's types (outlives
    // this). counters: outlives this.
    Connection(uint32_t index, int peer, bool channel, int fd, const TypeTable* table,
               size_t stagingBytes, size_t sendQueueBytes, SendCounters* counters);
    Connection(const Connection&) = delete;
    Connection& operator=(const Connection&) = delete;

    const uint32_t index;
    const int peer;
    const bool channel;  // the server end of a peer's direct channel
    const int fd;

    // ---- any thread ----

    struct SendResult {
        Status status;
        bool handOff = false;  // the queue needs the loop now: hand this connection to it
    };
    // Sends one frame whole (h.length is set from the body) before `deadline`: straight from
    // the caller's buffers when nobody else writes, else as a queued copy within the bound.
    // The loop thread (onLoop) never waits. OK means the caller's buffers may be reused.
    SendResult send(MessageHeader h, Buffers body, std::chrono::steady_clock::time_point deadline,
                    bool onLoop);

    // True once closed (by the loop, or by stop); then every send fails with the reason.
    bool closed() const { return closed_.load(std::memory_order_acquire); }
    std::string closeReason() const;
    bool queueEmpty() const;

    // ---- loop thread ----

    enum class LoopSend : uint8_t {
        kReady,       // msg describes the queued bytes: submit one sendmsg of it
        kEmpty,       // nothing queued; the loop gave the socket back
        kWriterBusy,  // a calling thread is writing; it hands the queue over when done
        kClosed,      // closed meanwhile: finalize
    };
    // Points msg/iov at up to kMaxIov queued frames (the first past what was already sent).
    LoopSend prepareLoopSend();
    // The loop's sendmsg wrote `bytes`: drops what went out. Returns true if more is queued
    // (send again); false: the loop gave the socket back. Wakes waiting senders at the queue's
    // low-water mark.
    bool loopSent(size_t bytes);
    // Marks the connection closed with `reason`, drops the queue, wakes waiting senders.
    // Returns false if it was closed already.
    bool markClosed(const char* reason);
    // True while a calling thread still writes to the descriptor (it must not be closed).
    bool writerActive() const;
    // stop(), after the loop ended: marks it closed ("stopped" unless it had a reason) and waits
    // (up to 5 s, shutting the socket down) until no calling thread writes to it any more.
    void closeForStop();

    // Loop thread only.
    FrameDecoder decoder;
    int inflight = 0;
    bool recvArmed = false;
    bool sendArmed = false;
    bool fdClosed = false;
    bool halfClosed = false;  // we sent FIN while stopping
    bool sawEof = false;
    bool sawBye = false;
    std::shared_ptr<PendingReply::State> receivingReply;  // body going to caller memory
    std::shared_ptr<PendingReply::State> abandonedReply;  // timed out mid-body; complete after recv
    msghdr msg{};
    iovec iov[kMaxIov];

private:
    const size_t sendQueueBytes_;
    SendCounters& counters_;

    mutable base::Mutex mu_;
    base::CondVar spaceCv_;
    // Whole frames (the first possibly part-sent).
    std::deque<std::vector<std::byte>> queue_ GUARDED_BY(mu_);
    size_t queuedBytes_ GUARDED_BY(mu_) = 0;
    size_t headSent_ GUARDED_BY(mu_) = 0;
    bool loopOwned_ GUARDED_BY(mu_) = false;     // the queue is non-empty; the loop drains it
    bool directWriter_ GUARDED_BY(mu_) = false;  // a calling thread writes, waiting for space
    int spaceWaiters_ GUARDED_BY(mu_) = 0;       // senders blocked in spaceCv_
    std::atomic<bool> closed_{false};  // written under mu_; read by the loop without it
    std::string closeReason_ GUARDED_BY(mu_);
};

}  // namespace vmdsm::net
