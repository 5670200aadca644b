// Direct channels (communicator.h, "LATENCY CHOICES", kDirect): the calling side of the extra
// authenticated connections this rank opens to every peer, reserved for blocking calls. The
// calling thread takes a channel, writes its request and waits in recv() on that socket itself,
// so the kernel wakes it directly when the reply arrives and the reply body lands in place.
// (The server ends are ordinary Connections served by the peer's event loop.)
//
// THREADS. DirectChannels::call() from any thread but the loop thread; one call holds a channel
// (its mutex) from the request's first byte to the reply's last. breakPeer() from the loop
// thread when the peer is gone (a blocked caller wakes with an error); closeAll() and clear()
// from the thread that stops or un-joins the Communicator.
#pragma once

#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <optional>
#include <vector>

#include "base/thread_annotations.h"
#include "net/communicator.h"
#include "net/pending_requests.h"
#include "net/socket.h"
#include "net/stats.h"
#include "net/wire.h"

namespace vmdsm::net {

// What a call needs from its Communicator: the type table (bounds, slots), request ids and
// counters, and the traffic counters.
struct DirectCallContext {
    const TypeTable& table;
    PendingRequests& requests;
    TrafficCounters& traffic;
};

// std::timed_mutex with the capability attribute (base::Mutex has no timed lock): a kDirect
// call waits for a busy channel up to its timeout.
class CAPABILITY("mutex") TimedMutex {
public:
    void lock() ACQUIRE() { mu_.lock(); }
    void unlock() RELEASE() { mu_.unlock(); }
    bool try_lock() TRY_ACQUIRE(true) { return mu_.try_lock(); }
    bool try_lock_until(std::chrono::steady_clock::time_point t) TRY_ACQUIRE(true) {
        return mu_.try_lock_until(t);
    }

private:
    std::timed_mutex mu_;
};

// Releases a TimedMutex the caller took (lock, try_lock or try_lock_until) at the end of scope.
class SCOPED_CAPABILITY TimedMutexHold {
public:
    TimedMutexHold(TimedMutex& mu, std::adopt_lock_t) REQUIRES(mu) : mu_(mu) {}
    ~TimedMutexHold() RELEASE() { mu_.unlock(); }
    TimedMutexHold(const TimedMutexHold&) = delete;
    TimedMutexHold& operator=(const TimedMutexHold&) = delete;

private:
    TimedMutex& mu_;
};

class DirectChannel {
public:
    DirectChannel(int p, int fd) : peer(p), fd_(fd) {}
    DirectChannel(const DirectChannel&) = delete;
    DirectChannel& operator=(const DirectChannel&) = delete;

    const int peer;
    TimedMutex mu;  // held by the calling thread for a whole call

    bool broken() const { return broken_.load(); }
    // Marks it broken and shuts the socket down (a caller blocked in recv() returns).
    void breakOff();
    // Marks it broken and closes the socket once no call holds it.
    void close() EXCLUDES(mu);

    // One request and its reply. The caller holds mu. A timeout before any byte of the reply
    // keeps the channel usable (the next call skips the late reply); any other failure breaks it.
    Result<Reply> call(MessageType type, Buffers body, const CallOptions& o,
                       const DirectCallContext& cx) REQUIRES(mu);

private:
    Status recvExact(void* data, size_t n, std::chrono::steady_clock::time_point deadline,
                     size_t* got = nullptr) REQUIRES(mu);

    // Used by the call holding mu; shut down (not closed) by breakOff() from any thread; closed
    // under mu by close().
    Fd fd_;
    std::atomic<bool> broken_{false};
    long rcvTimeoutMs_ GUARDED_BY(mu) = -1;  // SO_RCVTIMEO currently set
};

// The channels to every peer, fixed after join().
class DirectChannels {
public:
    void resize(int ranks) { byPeer_.resize(size_t(ranks)); }
    void add(int peer, int fd) {
        byPeer_[size_t(peer)].push_back(std::make_unique<DirectChannel>(peer, fd));
    }

    // A call on a free channel to `peer`. kAuto: only if one is free now, else nullopt (use the
    // loop path); kDirect: waits for one up to the timeout, an error if none works.
    std::optional<Result<Reply>> call(int peer, MessageType type, Buffers body,
                                      const CallOptions& o, const DirectCallContext& cx);
    void breakPeer(int peer);
    void closeAll();
    void clear();  // closes every channel (a failed join)

private:
    std::vector<std::vector<std::unique_ptr<DirectChannel>>> byPeer_;
};

}  // namespace vmdsm::net
