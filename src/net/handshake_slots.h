// HandshakeSlots: the bookkeeping that lets one listener serve many handshakes at once without
// letting strangers crowd out the real ranks (mesh_join.cpp).
//
// Before, the join's acceptor authenticated one connection at a time with the handshake timeout
// each, so four silent connections to rank 0 kept the real ranks out for four timeouts. Now each
// accepted connection gets a slot and its own thread and deadline; this class bounds how many
// are in progress, per source address and in all. When a new connection would pass a bound, an
// older one of that source (or, for the total bound, of any source) is evicted: its socket is
// shut down, so the blocking read in its handshake returns at once and its thread ends.
//
// Why evict instead of refusing the newcomer: the real ranks often share a source with whoever
// floods us (every rank on loopback, several ranks on one host, a NAT), so refusing at the cap
// would let a stranger hold the cap and keep a real rank out for as long as he likes. A real
// rank sends its whole Hello the moment it connects and answers the challenge within a round
// trip, so the victim is the oldest connection that has not sent a whole Hello yet (silent
// connections, slowloris; a Hello already waiting in the socket buffer counts as sent), else
// the oldest that has been waiting for its proof longer than `proofGrace`. Only when a source
// has neither (a cap's worth of connections that all sent a Hello within the grace) is the
// newcomer refused instead; a real rank to rank 0 then retries.
//
// THREADS. Every member function may be called from any thread (one mutex). A slot's descriptor
// is only shut down or peeked at, never closed, here, and only while the slot is held: the
// thread that owns the descriptor calls release() before it closes or hands over the
// descriptor, so a number the kernel reuses is never touched.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <list>
#include <optional>
#include <string>

#include "base/thread_annotations.h"

namespace vmdsm::net {

class HandshakeSlots {
public:
    using Clock = std::chrono::steady_clock;
    struct Limits {
        size_t perSource = 16;  // handshakes in progress from one source address
        size_t total = 128;     // and from all sources
        size_t helloBytes = 0;  // a whole Hello on the wire (frame header and body)
        std::chrono::milliseconds proofGrace{1000};
    };
    explicit HandshakeSlots(Limits limits) : limits_(limits) {}
    HandshakeSlots(const HandshakeSlots&) = delete;
    HandshakeSlots& operator=(const HandshakeSlots&) = delete;

    // Takes a slot for the new connection `fd` from `source` (an address without the port),
    // evicting an older slot where a bound is reached (header). Returns the slot's id, or 0 when
    // the newcomer is refused (the caller closes it).
    uint64_t admit(int fd, const std::string& source);
    // The slot's connection has sent a whole Hello and is being challenged.
    void helloReceived(uint64_t id);
    // The handshake is over (either way); the slot's descriptor is not touched after this.
    // True when the slot had been evicted (its handshake failed because of it).
    bool release(uint64_t id);
    // Shuts down every slot still held (the join is over; their threads end at once).
    void shutdownAll();

    size_t inProgress() const;  // slots held and not evicted
    uint64_t evictions() const;

private:
    struct Slot {
        uint64_t id;
        int fd;
        std::string source;
        std::optional<Clock::time_point> helloAt;  // when its Hello was read
        bool evicted = false;
    };
    bool helloSent(const Slot& s) const;
    // Evicts the slot to go first among those `pick` accepts (header). False when none may go.
    template <typename Pick>
    bool evictOne(Pick pick) REQUIRES(mu_);

    const Limits limits_;
    mutable base::Mutex mu_;
    std::list<Slot> slots_ GUARDED_BY(mu_);  // oldest first
    uint64_t nextId_ GUARDED_BY(mu_) = 1;
    uint64_t evictions_ GUARDED_BY(mu_) = 0;
};

}  // namespace vmdsm::net
