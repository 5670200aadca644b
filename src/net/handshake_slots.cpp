#include "net/handshake_slots.h"

#include <sys/ioctl.h>
#include <sys/socket.h>

#include <algorithm>

namespace vmdsm::net {

bool HandshakeSlots::helloSent(const Slot& s) const {
    if (s.helloAt) return true;
    int queued = 0;  // its thread has not read it yet, but the whole Hello is here
    return ::ioctl(s.fd, FIONREAD, &queued) == 0 && size_t(queued) >= limits_.helloBytes;
}

template <typename Pick>
bool HandshakeSlots::evictOne(Pick pick) {
    const auto now = Clock::now();
    Slot* victim = nullptr;
    for (Slot& s : slots_) {
        if (s.evicted || !pick(s)) continue;
        if (!helloSent(s)) {
            victim = &s;
            break;
        }
        if (!victim && s.helloAt && now - *s.helloAt > limits_.proofGrace) victim = &s;
    }
    if (!victim) return false;
    victim->evicted = true;
    ++evictions_;
    ::shutdown(victim->fd, SHUT_RDWR);  // its thread's poll/read returns now
    return true;
}

uint64_t HandshakeSlots::admit(int fd, const std::string& source) {
    base::MutexLock lk(mu_);
    size_t fromSource = 0, live = 0;
    for (const Slot& s : slots_) {
        if (s.evicted) continue;
        ++live;
        if (s.source == source) ++fromSource;
    }
    if (fromSource >= limits_.perSource) {
        if (!evictOne([&](const Slot& s) { return s.source == source; })) return 0;
    } else if (live >= limits_.total) {
        if (!evictOne([](const Slot&) { return true; })) return 0;
    }
    uint64_t id = nextId_++;
    slots_.push_back(Slot{id, fd, source, std::nullopt, false});
    return id;
}

void HandshakeSlots::helloReceived(uint64_t id) {
    base::MutexLock lk(mu_);
    for (Slot& s : slots_)
        if (s.id == id) s.helloAt = Clock::now();
}

bool HandshakeSlots::release(uint64_t id) {
    base::MutexLock lk(mu_);
    auto it = std::find_if(slots_.begin(), slots_.end(), [&](const Slot& s) { return s.id == id; });
    if (it == slots_.end()) return false;
    bool evicted = it->evicted;
    slots_.erase(it);
    return evicted;
}

void HandshakeSlots::shutdownAll() {
    base::MutexLock lk(mu_);
    for (Slot& s : slots_) {
        if (!s.evicted) ::shutdown(s.fd, SHUT_RDWR);
        s.evicted = true;
    }
}

size_t HandshakeSlots::inProgress() const {
    base::MutexLock lk(mu_);
    return size_t(std::count_if(slots_.begin(), slots_.end(),
                                [](const Slot& s) { return !s.evicted; }));
}

uint64_t HandshakeSlots::evictions() const {
    base::MutexLock lk(mu_);
    return evictions_;
}

}  // namespace vmdsm::net
