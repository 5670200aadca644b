#include "vmdsm/page_dsm.h"

#include <fcntl.h>
#include <linux/userfaultfd.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <sys/eventfd.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <thread>

#include "vmdsm/replicated_store.h"
#include "vmdsm/userfaultfd.h"

#ifndef MADV_POPULATE_READ
#define MADV_POPULATE_READ 22
#endif

namespace vmdsm::dsm {

namespace {

constexpr uint64_t kPage = 4096;

uint64_t nowNs() {
    return uint64_t(std::chrono::duration_cast<std::chrono::nanoseconds>(
                        std::chrono::steady_clock::now().time_since_epoch())
                        .count());
}

int64_t nowMs() { return int64_t(nowNs() / 1000000); }

std::string hexAddr(const void* p) {
    char b[32];
    std::snprintf(b, sizeof b, "%p", p);
    return b;
}

void pinTo(int cpu) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(cpu, &set);
    (void)pthread_setaffinity_np(pthread_self(), sizeof set, &set);
}

}  // namespace

Result<std::unique_ptr<PageDsm>> PageDsm::create(const volume::BrickLayout& layout,
                                                 const OwnershipMap& owners, int rank,
                                                 const BrickSource* source,
                                                 BrickTransport& transport, PageDsmConfig config) {
    const uint64_t brick = layout.bytesPerBrick();
    if (config.unitBytes == 0 || config.unitBytes % kPage != 0)
        return fail("page DSM: unit of ", config.unitBytes, " bytes is not a multiple of the ",
                    kPage, "-byte page");
    if (brick % config.unitBytes != 0)
        return fail("page DSM: unit of ", config.unitBytes, " bytes does not divide the ", brick,
                    "-byte level-3 brick (choose --page 4k, or a brick shape whose bricks are a "
                    "multiple of the unit)");
    if (config.cacheBytes < config.unitBytes)
        return fail("page DSM: cache budget of ", config.cacheBytes,
                    " bytes is smaller than one unit (", config.unitBytes, " bytes)");
    if (owners.numBricks() != layout.numBricks())
        return fail("page DSM: ownership map covers ", owners.numBricks(), " bricks, volume has ",
                    layout.numBricks());
    if (owners.ownedCount(rank) > 0 && !source)
        return fail("page DSM: rank ", rank, " owns ", owners.ownedCount(rank),
                    " bricks but has no brick source");
    if (config.handlerThreads == 0) config.handlerThreads = 1;
    if (config.evictBatchBytes == 0)
        config.evictBatchBytes = std::max(config.unitBytes, config.cacheBytes / 16);
    std::unique_ptr<PageDsm> d(new PageDsm(layout, owners, rank, source, transport, std::move(config)));
    VMDSM_TRY(d->start());
    return d;
}

PageDsm::PageDsm(const volume::BrickLayout& layout, const OwnershipMap& owners, int rank,
                 const BrickSource* source, BrickTransport& transport, PageDsmConfig config)
    : layout_(layout),
      owners_(owners),
      rank_(rank),
      source_(source),
      transport_(transport),
      config_(std::move(config)) {}

Status PageDsm::start() {
    bytes_ = layout_.totalBytes();
    numUnits_ = bytes_ / config_.unitBytes;
    unitsPerBrick_ = layout_.bytesPerBrick() / config_.unitBytes;
    const bool minor = config_.resolve == PageDsmConfig::Resolve::kContinue;

    // 1. The region (and, in the memfd mode, its alias).
    if (minor) {
        memfd_ = ::memfd_create("vmdsm-page-dsm", MFD_CLOEXEC);
        if (memfd_ < 0) return fail("page DSM: memfd_create: ", std::strerror(errno));
        if (::ftruncate(memfd_, off_t(bytes_)) != 0)
            return fail("page DSM: sizing the memfd to ", bytes_, " bytes: ", std::strerror(errno));
        void* a = ::mmap(nullptr, bytes_, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_NORESERVE,
                         memfd_, 0);
        if (a == MAP_FAILED) return fail("page DSM: mapping the alias: ", std::strerror(errno));
        alias_ = static_cast<uint8_t*>(a);
        void* m = ::mmap(nullptr, bytes_, PROT_READ, MAP_SHARED | MAP_NORESERVE, memfd_, 0);
        if (m == MAP_FAILED) return fail("page DSM: mapping the region: ", std::strerror(errno));
        base_ = static_cast<uint8_t*>(m);
    } else {
        void* m = ::mmap(nullptr, bytes_, PROT_READ | PROT_WRITE,
                         MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
        if (m == MAP_FAILED)
            return fail("page DSM: mapping ", bytes_, " bytes: ", std::strerror(errno));
        base_ = static_cast<uint8_t*>(m);
    }
    // 4 KB pages everywhere: faults, copies and MADV_DONTNEED stay per unit.
    (void)::madvise(base_, bytes_, MADV_NOHUGEPAGE);
    if (alias_) (void)::madvise(alias_, bytes_, MADV_NOHUGEPAGE);

    // 2. Owned bricks, filled in parallel before registration (plain writes, no faults).
    state_.reset(new std::atomic<uint8_t>[numUnits_]);
    ownerFailed_.reset(new std::atomic<bool>[size_t(std::max(1, transport_.size()))]);
    for (int i = 0; i < std::max(1, transport_.size()); ++i) ownerFailed_[size_t(i)] = false;
    for (uint64_t u = 0; u < numUnits_; ++u) state_[u].store(kAbsent, std::memory_order_relaxed);
    const std::vector<uint64_t> owned = owners_.ownedBricks(rank_);
    const uint64_t bpb = layout_.bytesPerBrick();
    ownedBytes_ = owned.size() * bpb;
    if (!owned.empty()) {
        Status filled = fillBricksParallel(*source_, owned, minor ? alias_ : base_, false,
                                           config_.fillThreads);
        if (!filled.ok())
            return fail("page DSM: filling the owned bricks of rank ", rank_, " from ",
                        filled.message());
        for (uint64_t b : owned) {
            for (uint64_t k = 0; k < unitsPerBrick_; ++k)
                state_[b * unitsPerBrick_ + k].store(kOwned, std::memory_order_relaxed);
            if (minor) {
                // Map the owned pages in the registered view now, so reading them never faults.
                if (::madvise(base_ + b * bpb, bpb, MADV_POPULATE_READ) != 0) {
                    volatile uint8_t sink = 0;
                    for (uint64_t o = 0; o < bpb; o += kPage) sink = sink + base_[b * bpb + o];
                    (void)sink;
                }
            }
        }
    }
    if (!minor && ::mprotect(base_, bytes_, PROT_READ) != 0)
        return fail("page DSM: mprotect: ", std::strerror(errno));

    // 3. userfaultfd on everything (owned pages are present and never fault).
    auto fd = uffd::open(minor ? (UFFD_FEATURE_MISSING_SHMEM | UFFD_FEATURE_MINOR_SHMEM) : 0);
    if (!fd) return fail("page DSM: ", fd.message());
    uffd_ = *fd;
    VMDSM_TRY(uffd::registerRange(uffd_, base_, bytes_,
                                  minor ? (UFFDIO_REGISTER_MODE_MISSING | UFFDIO_REGISTER_MODE_MINOR)
                                        : UFFDIO_REGISTER_MODE_MISSING));
    wakeFd_ = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
    if (wakeFd_ < 0) return fail("page DSM: eventfd: ", std::strerror(errno));

    // 4. Handlers, then serving.
    for (unsigned i = 0; i < config_.handlerThreads; ++i)
        handlers_.emplace_back([this, i] { handlerLoop(i); });
    transport_.setServer([this](uint64_t off, uint64_t n) { return serve(off, n); });
    return {};
}

PageDsm::~PageDsm() {
    if (wakeFd_ >= 0 || uffd_ >= 0) transport_.setServer({});
    if (wakeFd_ >= 0) {
        uint64_t one = 1;
        (void)!::write(wakeFd_, &one, sizeof one);
    }
    for (auto& t : handlers_) t.join();
    // Closing the descriptor releases any thread still blocked in a fault (it then reads zeros).
    if (uffd_ >= 0) ::close(uffd_);
    if (wakeFd_ >= 0) ::close(wakeFd_);
    if (base_) ::munmap(base_, bytes_);
    if (alias_) ::munmap(alias_, bytes_);
    if (memfd_ >= 0) ::close(memfd_);
}

void PageDsm::handlerLoop(unsigned index) noexcept {
    char name[16];
    std::snprintf(name, sizeof name, "uffd-%d-%u", rank_, index);
    pthread_setname_np(pthread_self(), name);
    if (!config_.handlerCpus.empty())
        pinTo(config_.handlerCpus[index % config_.handlerCpus.size()]);
    const bool minor = config_.resolve == PageDsmConfig::Resolve::kContinue;
    uint8_t* buffer = nullptr;
    if (!minor) {
        buffer = static_cast<uint8_t*>(std::aligned_alloc(kPage, config_.unitBytes));
        if (!buffer) {
            recordFailure("cannot allocate the fault buffer");
            return;
        }
    }
    uffd_msg msgs[32];
    pollfd fds[2] = {{uffd_, POLLIN, 0}, {wakeFd_, POLLIN, 0}};
    for (;;) {
        // Zero-filled stand-ins whose grace period is over go first (poll wakes up for them).
        const int dueMs = stale_.load(std::memory_order_acquire) ? dropPoisoned(false) : -1;
        // Drain first: a fault is usually already queued when we are woken.
        ssize_t n = ::read(uffd_, msgs, sizeof msgs);
        if (n > 0) {
            for (size_t i = 0; i < size_t(n) / sizeof(uffd_msg); ++i)
                if (msgs[i].event == UFFD_EVENT_PAGEFAULT)
                    handleFault(msgs[i].arg.pagefault.address, buffer);
            continue;
        }
        if (n < 0 && errno != EAGAIN && errno != EINTR) {
            recordFailure(std::string("reading the userfaultfd: ") + std::strerror(errno));
            break;
        }
        fds[0].revents = fds[1].revents = 0;
        if (::poll(fds, 2, dueMs < 0 ? -1 : std::max(1, dueMs)) < 0 && errno != EINTR) break;
        if (fds[1].revents) break;
    }
    std::free(buffer);
}

void PageDsm::handleFault(uint64_t addr, uint8_t* buffer) noexcept {
    const uint64_t t0 = nowNs();
    const uint64_t base = uint64_t(reinterpret_cast<uintptr_t>(base_));
    if (addr < base || addr >= base + bytes_) return;
    const uint64_t unit = (addr - base) / config_.unitBytes;
    c_.faults.fetch_add(1, std::memory_order_relaxed);
    for (;;) {
        uint8_t s = state_[unit].load(std::memory_order_acquire);
        if (s == kAbsent) {
            if (state_[unit].compare_exchange_weak(s, kFetching, std::memory_order_acq_rel))
                break;
            continue;
        }
        if (s == kEvicting) {  // being dropped right now: fetch it again once it is gone
            std::this_thread::yield();
            continue;
        }
        // kFetching: the fetch in flight wakes every waiter of the unit. kPresent/kPoisoned/
        // kOwned: already resolved; waking the page is harmless and covers a late message (a
        // poisoned unit's reader was counted when it was zero-filled: read_mark.h).
        c_.duplicateFaults.fetch_add(1, std::memory_order_relaxed);
        if (s != kFetching)
            (void)uffd::wake(uffd_, reinterpret_cast<void*>(addr & ~(kPage - 1)), kPage);
        return;
    }
    bool fromFallback = false;
    Status st = fillUnit(unit, buffer, &fromFallback);
    if (st.ok()) st = resolveUnit(unit, buffer);
    if (!st.ok()) {
        poisonUnit(unit, st.message());
        return;
    }
    state_[unit].store(kPresent, std::memory_order_release);
    insertAndMaybeEvict(unit);
    faultLatency_.record(nowNs() - t0);
}

Status PageDsm::fillUnit(uint64_t unit, uint8_t* buffer, bool* fromFallback) {
    const bool minor = config_.resolve == PageDsmConfig::Resolve::kContinue;
    uint8_t* dst = minor ? aliasAddress(unit) : buffer;
    const uint64_t brick = unit / unitsPerBrick_;
    const uint64_t offset = unit * config_.unitBytes;
    const uint64_t inBrick = offset - brick * layout_.bytesPerBrick();
    const int owner = owners_.owner(brick);
    Status st;
    if (owner == rank_) {
        st = source_ ? source_->fillRange(brick, inBrick, dst, config_.unitBytes)
                     : Status(fail("no brick source"));
    } else if (owner < transport_.size() && ownerFailed_[size_t(owner)].load(std::memory_order_acquire)) {
        st = fail("rank ", owner, " failed an earlier request and is no longer asked");
    } else {
        st = transport_.fetch(owner, offset, dst, config_.unitBytes, config_.fetchTimeout);
        if (st.ok()) {
            c_.fetches.fetch_add(1, std::memory_order_relaxed);
            c_.fetchedBytes.fetch_add(config_.unitBytes, std::memory_order_relaxed);
            return {};
        }
        if (owner < transport_.size()) ownerFailed_[size_t(owner)].store(true, std::memory_order_release);
    }
    std::string why = st.message();
    if (owner != rank_ && config_.fallbackToSource && source_ && source_->anyNodeCanFill()) {
        Status fb = source_->fillRange(brick, inBrick, dst, config_.unitBytes);
        if (fb.ok()) {
            *fromFallback = true;
            if (c_.fallbackFills.fetch_add(1, std::memory_order_relaxed) == 0)
                std::fprintf(stderr,
                             "vmdsm: rank %d: page %s (brick %llu) owned by rank %d: %s; filling "
                             "from %s instead\n",
                             rank_, hexAddr(unitAddress(unit)).c_str(), (unsigned long long)brick,
                             owner, why.c_str(), source_->describe().c_str());
            return {};
        }
        why += "; fallback to " + source_->describe() + " failed too: " + fb.message();
    }
    return fail("page ", hexAddr(unitAddress(unit)), " (brick ", brick, ", unit ", unit,
                ") owned by rank ", owner, " cannot be filled: ", why);
}

Status PageDsm::resolveUnit(uint64_t unit, const uint8_t* buffer) {
    if (config_.resolve == PageDsmConfig::Resolve::kContinue)
        return uffd::continueRange(uffd_, unitAddress(unit), config_.unitBytes);
    return uffd::copy(uffd_, unitAddress(unit), buffer, config_.unitBytes);
}

void PageDsm::poisonUnit(uint64_t unit, const std::string& why) {
    // Counted before any reader can see the zeros (read_mark.h): stale first, then the sequence
    // (recordFailure), and status() says why before the faulting thread runs on.
    stale_.fetch_add(1, std::memory_order_seq_cst);
    recordFailure(why);
    // Release the faulting thread(s): zeros, never a hang.
    if (config_.resolve == PageDsmConfig::Resolve::kContinue) {
        std::memset(aliasAddress(unit), 0, config_.unitBytes);
        (void)uffd::continueRange(uffd_, unitAddress(unit), config_.unitBytes);
    } else {
        (void)uffd::zeroRange(uffd_, unitAddress(unit), config_.unitBytes);
    }
    state_[unit].store(kPoisoned, std::memory_order_release);
    {
        std::lock_guard<std::mutex> lk(poisonMu_);
        poisoned_.emplace_back(unit, nowMs());
    }
}

int PageDsm::dropPoisoned(bool all) {
    std::vector<uint64_t> due;
    int nextMs = -1;
    {
        std::lock_guard<std::mutex> lk(poisonMu_);
        const int64_t now = nowMs();
        size_t i = 0;
        for (; i < poisoned_.size(); ++i) {
            const int64_t age = now - poisoned_[i].second;
            if (!all && age < config_.poisonGraceMs) {
                nextMs = int(config_.poisonGraceMs - age);
                break;
            }
            due.push_back(poisoned_[i].first);
        }
        poisoned_.erase(poisoned_.begin(), poisoned_.begin() + std::ptrdiff_t(i));
    }
    std::vector<uint64_t> victims;
    for (uint64_t u : due) {
        uint8_t s = kPoisoned;
        if (state_[u].compare_exchange_strong(s, kEvicting, std::memory_order_acq_rel))
            victims.push_back(u);
    }
    if (!victims.empty()) {
        std::sort(victims.begin(), victims.end());
        zapUnits(victims);
        for (uint64_t u : victims) state_[u].store(kAbsent, std::memory_order_release);
    }
    // Every unit taken off the list stops counting, also one a reload already dropped.
    if (!due.empty()) stale_.fetch_sub(due.size(), std::memory_order_seq_cst);
    return nextMs;
}

ReadMark PageDsm::readMark() const {
    ReadMark m;
    m.failures = failureSeq_.load(std::memory_order_seq_cst);  // before stale_ (read_mark.h)
    m.stale = stale_.load(std::memory_order_seq_cst) != 0;
    return m;
}

bool PageDsm::readsClean(const ReadMark& mark) const {
    std::atomic_thread_fence(std::memory_order_seq_cst);  // the reads come before this load
    return !mark.stale && failureSeq_.load(std::memory_order_seq_cst) == mark.failures;
}

void PageDsm::recordFailure(const std::string& why) {
    c_.failures.fetch_add(1, std::memory_order_relaxed);
    failureSeq_.fetch_add(1, std::memory_order_seq_cst);
    bool first = false;
    {
        std::lock_guard<std::mutex> lk(errorMu_);
        if (error_.empty()) {
            error_ = "page DSM on rank " + std::to_string(rank_) + ": " + why;
            first = true;
        }
    }
    failed_.store(true, std::memory_order_release);
    if (first && config_.onError) config_.onError(Error{error_});
}

void PageDsm::insertAndMaybeEvict(uint64_t unit) {
    std::lock_guard<std::mutex> lk(cacheMu_);
    fifo_.push_back(unit);
    const uint64_t cached = cachedBytes_.fetch_add(config_.unitBytes) + config_.unitBytes;
    if (cached > config_.cacheBytes) {
        const uint64_t target = config_.cacheBytes > config_.evictBatchBytes
                                    ? config_.cacheBytes - config_.evictBatchBytes
                                    : 0;
        evictLocked(target, unit);
    }
}

void PageDsm::evictLocked(uint64_t targetBytes, uint64_t keep) {
    std::vector<uint64_t> victims;
    while (cachedBytes_.load() > targetBytes && fifoHead_ < fifo_.size()) {
        const uint64_t u = fifo_[fifoHead_];
        if (u == keep && fifoHead_ + 1 == fifo_.size()) break;  // never the unit just fetched
        ++fifoHead_;
        uint8_t s = kPresent;
        if (!state_[u].compare_exchange_strong(s, kEvicting, std::memory_order_acq_rel)) continue;
        victims.push_back(u);
        cachedBytes_.fetch_sub(config_.unitBytes);
    }
    if (fifoHead_ > 1024 && fifoHead_ * 2 > fifo_.size()) {
        fifo_.erase(fifo_.begin(), fifo_.begin() + std::ptrdiff_t(fifoHead_));
        fifoHead_ = 0;
    }
    if (!victims.empty()) dropUnits(victims);
}

void PageDsm::dropUnits(const std::vector<uint64_t>& victimsIn) {
    std::vector<uint64_t> v = victimsIn;
    std::sort(v.begin(), v.end());
    zapUnits(v);
    for (uint64_t u : v) state_[u].store(kAbsent, std::memory_order_release);
    c_.evictions.fetch_add(v.size(), std::memory_order_relaxed);
    c_.evictedBytes.fetch_add(v.size() * config_.unitBytes, std::memory_order_relaxed);
    c_.evictionBatches.fetch_add(1, std::memory_order_relaxed);
}

void PageDsm::zapUnits(const std::vector<uint64_t>& v) {
    const uint64_t ub = config_.unitBytes;
    for (size_t i = 0; i < v.size();) {
        size_t j = i + 1;
        while (j < v.size() && v[j] == v[j - 1] + 1) ++j;
        const uint64_t off = v[i] * ub, len = (j - i) * ub;
        if (config_.resolve == PageDsmConfig::Resolve::kContinue) {
            // Frees the page-cache pages and zaps both views: the next touch is a missing fault.
            if (::fallocate(memfd_, FALLOC_FL_PUNCH_HOLE | FALLOC_FL_KEEP_SIZE, off_t(off),
                            off_t(len)) != 0)
                (void)::madvise(base_ + off, len, MADV_DONTNEED);
        } else {
            (void)::madvise(base_ + off, len, MADV_DONTNEED);
        }
        i = j;
    }
}

void PageDsm::evictAll() {
    std::lock_guard<std::mutex> lk(cacheMu_);
    evictLocked(0, ~uint64_t(0));
    fifo_.clear();
    fifoHead_ = 0;
}

Status PageDsm::reload(const BrickSource& source) {
    const volume::BrickLayout& l = source.layout();
    if (l.totalBytes() != bytes_ || l.bytesPerBrick() != layout_.bytesPerBrick() ||
        l.numBricks() != layout_.numBricks())
        return fail("page DSM reload on rank ", rank_, ": ", source.describe(),
                    " has another layout than the volume (", l.numBricks(), " bricks of ",
                    l.bytesPerBrick(), " bytes, not ", layout_.numBricks(), " of ",
                    layout_.bytesPerBrick(), ")");
    // The handler wakes a faulting reader (UFFDIO_COPY) before it marks the unit present, so a
    // reader that has just finished can find its last unit still "fetching" for a moment: wait
    // for such states to settle (bounded) before calling it a fault in flight.
    const auto settle = std::chrono::steady_clock::now() + std::chrono::seconds(2);
    for (uint64_t u = 0; u < numUnits_; ++u) {
        uint8_t s = state_[u].load(std::memory_order_acquire);
        while ((s == kFetching || s == kEvicting) && std::chrono::steady_clock::now() < settle) {
            std::this_thread::sleep_for(std::chrono::microseconds(200));
            s = state_[u].load(std::memory_order_acquire);
        }
        if (s == kFetching || s == kEvicting)
            return fail("page DSM reload on rank ", rank_, ": unit ", u, " (brick ",
                        u / unitsPerBrick_, ") is being ", s == kFetching ? "fetched" : "evicted",
                        "; reload only between frames");
    }
    evictAll();
    (void)dropPoisoned(true);  // no reader now: the stand-ins go at once
    const bool minor = config_.resolve == PageDsmConfig::Resolve::kContinue;
    const std::vector<uint64_t> owned = owners_.ownedBricks(rank_);
    if (!owned.empty()) {
        // Copy mode: the registered view is read-only; open it for the refill (owned pages are
        // present, so the writes never fault) and close it again. Memfd mode: the alias.
        if (!minor && ::mprotect(base_, bytes_, PROT_READ | PROT_WRITE) != 0)
            return fail("page DSM reload on rank ", rank_, ": mprotect: ", std::strerror(errno));
        Status filled = fillBricksParallel(source, owned, minor ? alias_ : base_, false,
                                           config_.fillThreads);
        if (!minor && ::mprotect(base_, bytes_, PROT_READ) != 0 && filled.ok())
            filled = fail("mprotect: ", std::strerror(errno));
        if (!filled.ok()) {
            recordFailure("refilling the owned bricks from " + filled.message());
            return status();
        }
    }
    source_ = &source;
    return {};
}

bool PageDsm::isResident(uint64_t offset) const {
    if (offset >= bytes_) return false;
    const uint8_t s = state_[offset / config_.unitBytes].load(std::memory_order_acquire);
    return s == kOwned || s == kPresent;
}

Result<const uint8_t*> PageDsm::serve(uint64_t offset, uint64_t n) const {
    const uint64_t bpb = layout_.bytesPerBrick();
    if (offset >= bytes_ || n > bytes_ - offset || n == 0)
        return fail("range ", offset, "+", n, " outside the ", bytes_, "-byte volume");
    const uint64_t brick = offset / bpb;
    if ((offset + n - 1) / bpb != brick) return fail("range ", offset, "+", n, " spans two bricks");
    if (!owners_.owns(rank_, brick))
        return fail("brick ", brick, " is owned by rank ", owners_.owner(brick), ", not ", rank_);
    // Owned memory is always present: reading or sending it never faults.
    return static_cast<const uint8_t*>((alias_ ? alias_ : base_) + offset);
}

Status PageDsm::status() const {
    if (!failed_.load(std::memory_order_acquire)) return {};
    std::lock_guard<std::mutex> lk(errorMu_);
    return Error{error_};
}

PageDsmStats PageDsm::stats() const {
    PageDsmStats s;
    s.faults = c_.faults.load();
    s.duplicateFaults = c_.duplicateFaults.load();
    s.fetches = c_.fetches.load();
    s.fetchedBytes = c_.fetchedBytes.load();
    s.fallbackFills = c_.fallbackFills.load();
    s.evictions = c_.evictions.load();
    s.evictedBytes = c_.evictedBytes.load();
    s.evictionBatches = c_.evictionBatches.load();
    s.failures = c_.failures.load();
    s.cachedBytes = cachedBytes_.load();
    s.ownedBytes = ownedBytes_;
    return s;
}

void PageDsm::resetStats() {
    c_.faults = 0;
    c_.duplicateFaults = 0;
    c_.fetches = 0;
    c_.fetchedBytes = 0;
    c_.fallbackFills = 0;
    c_.evictions = 0;
    c_.evictedBytes = 0;
    c_.evictionBatches = 0;
    faultLatency_.reset();
}

}  // namespace vmdsm::dsm
