#include "vmdsm/object_dsm.h"

#include <sys/mman.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>
#include <thread>


#include "vmdsm/replicated_store.h"

namespace vmdsm::dsm {

namespace {

uint64_t nowNs() {
    return uint64_t(std::chrono::duration_cast<std::chrono::nanoseconds>(
                        std::chrono::steady_clock::now().time_since_epoch())
                        .count());
}

Result<uint8_t*> mapBytes(uint64_t n, const char* what) {
    if (n == 0) return static_cast<uint8_t*>(nullptr);
    void* p = ::mmap(nullptr, n, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE,
                     -1, 0);
    if (p == MAP_FAILED) return fail("object DSM: mapping ", n, " bytes for the ", what, ": ",
                                     std::strerror(errno));
    return static_cast<uint8_t*>(p);
}

}  // namespace

Result<std::unique_ptr<ObjectDsm>> ObjectDsm::create(const volume::BrickLayout& layout,
                                                     const OwnershipMap& owners, int rank,
                                                     const BrickSource* source,
                                                     BrickTransport& transport,
                                                     ObjectDsmConfig config) {
    const uint64_t bpb = layout.bytesPerBrick();
    if (config.assoc < 1 || config.assoc > 64)
        return fail("object DSM: associativity ", config.assoc, " outside 1..64");
    if (config.cacheBytes < bpb * config.assoc)
        return fail("object DSM: cache budget of ", config.cacheBytes,
                    " bytes is smaller than one set of ", config.assoc, " brick(s) of ", bpb,
                    " bytes");
    if (owners.numBricks() != layout.numBricks())
        return fail("object DSM: ownership map covers ", owners.numBricks(), " bricks, volume has ",
                    layout.numBricks());
    if ((layout.numBricks() + 1) >= (uint64_t(1) << (64 - kTagShift)))
        return fail("object DSM: ", layout.numBricks(), " bricks exceed the tag width");
    if (owners.ownedCount(rank) > 0 && !source)
        return fail("object DSM: rank ", rank, " owns ", owners.ownedCount(rank),
                    " bricks but has no brick source");
    std::unique_ptr<ObjectDsm> d(new ObjectDsm(layout, owners, rank, source, transport, std::move(config)));
    VMDSM_TRY(d->start());
    return d;
}

ObjectDsm::ObjectDsm(const volume::BrickLayout& layout, const OwnershipMap& owners, int rank,
                     const BrickSource* source, BrickTransport& transport, ObjectDsmConfig config)
    : layout_(layout),
      owners_(owners),
      rank_(rank),
      source_(source),
      transport_(transport),
      config_(std::move(config)) {}

Status ObjectDsm::start() {
    brickBytes_ = layout_.bytesPerBrick();
    assoc_ = config_.assoc;
    numSlots_ = config_.cacheBytes / brickBytes_;
    // Never more slots than remote bricks (a bigger cache would only cost address space).
    numSlots_ = std::min<uint64_t>(numSlots_, std::max<uint64_t>(layout_.numBricks(), assoc_));
    numSets_ = std::max<uint64_t>(1, numSlots_ / assoc_);
    numSlots_ = numSets_ * assoc_;
    if (numSlots_ >= kResidentSlot) return fail("object DSM: too many cache slots");

    const uint64_t vpb = layout_.voxelsPerBrick();
    std::vector<uint32_t>* lt[3] = {&lx_, &ly_, &lz_};
    const uint64_t* tt[3] = {layout_.tableX(), layout_.tableY(), layout_.tableZ()};
    const uint64_t* bt[3] = {layout_.brickTableX(), layout_.brickTableY(), layout_.brickTableZ()};
    for (int a = 0; a < 3; ++a) {
        lt[a]->resize(layout_.paddedDims()[a]);
        for (uint64_t c = 0; c < layout_.paddedDims()[a]; ++c)
            (*lt[a])[c] = uint32_t(tt[a][c] - bt[a][c] * vpb);
    }

    const std::vector<uint64_t> owned = owners_.ownedBricks(rank_);
    residentBytes_ = owned.size() * brickBytes_;
    auto r = mapBytes(residentBytes_, "resident set");
    if (!r) return r.error();
    resident_ = *r;
    cacheBytes_ = numSlots_ * brickBytes_;
    auto c = mapBytes(cacheBytes_, "cache");
    if (!c) return c.error();
    cache_ = *c;
    auto z = mapBytes(brickBytes_, "zero brick");  // untouched anonymous pages read as zeros
    if (!z) return z.error();
    zeroBrick_ = *z;
    setStride_ = (uint64_t(assoc_) * 8 + 63) / 64 * 8;
    words_ = static_cast<std::atomic<uint64_t>*>(
        std::aligned_alloc(64, numSets_ * setStride_ * sizeof(std::atomic<uint64_t>)));
    stamps_ = static_cast<std::atomic<uint64_t>*>(
        std::aligned_alloc(64, (numSlots_ * sizeof(std::atomic<uint64_t>) + 63) / 64 * 64));
    if (!words_ || !stamps_) return fail("object DSM: cannot allocate ", numSlots_, " slots");
    for (uint64_t i = 0; i < numSets_ * setStride_; ++i) new (&words_[i]) std::atomic<uint64_t>(0);
    for (uint64_t i = 0; i < numSlots_; ++i) new (&stamps_[i]) std::atomic<uint64_t>(0);
    ownerFailed_.reset(new std::atomic<bool>[size_t(std::max(1, transport_.size()))]);
    for (int i = 0; i < std::max(1, transport_.size()); ++i) ownerFailed_[size_t(i)] = false;
    setLocks_.reset(new std::mutex[kLocks]);

    if (!owned.empty()) {
        Status filled = fillBricksParallel(*source_, owned, resident_, true, config_.fillThreads);
        if (!filled.ok())
            return fail("object DSM: filling the resident set of rank ", rank_, " from ",
                        filled.message());
    }
    transport_.setServer([this](uint64_t off, uint64_t n) { return serve(off, n); });
    return {};
}

ObjectDsm::~ObjectDsm() {
    transport_.setServer({});
    if (resident_) ::munmap(resident_, residentBytes_);
    if (cache_) ::munmap(cache_, cacheBytes_);
    if (zeroBrick_) ::munmap(zeroBrick_, brickBytes_);
    std::free(words_);
    std::free(stamps_);
}

ObjectDsm::Pin ObjectDsm::acquireSlow(uint64_t b, AccessCounters* counters) {
    const uint64_t tag = (b + 1) << kTagShift;
    const uint64_t set = b % numSets_;
    const uint32_t first = uint32_t(set) * assoc_;
    std::atomic<uint64_t>* words = words_ + set * setStride_;
    const uint64_t t0 = nowNs();
    const uint64_t deadline = t0 + uint64_t(config_.fetchTimeout.count()) * 1000000ull;
    bool countedWait = false;
    for (unsigned spins = 0;; ++spins) {
        // 1. Present now (another thread loaded it), or being loaded: wait for that load.
        bool loading = false;
        for (uint32_t w = 0; w < assoc_; ++w) {
            uint64_t word = words[w].load(std::memory_order_acquire);
            while ((word & kTagMask) == tag && !(word & kLoading)) {
                if (words[w].compare_exchange_weak(word, word + 1, std::memory_order_acquire)) {
                    if (assoc_ > 1) touch(first + w);
                    // Waited for someone else's fetch: a miss for this thread too.
                    if (counters) ++counters->misses;
                    return {cache_ + uint64_t(first + w) * brickBytes_, first + w};
                }
            }
            if ((word & kTagMask) == tag) loading = true;
        }
        if (!loading) {
            // 2. Claim a victim under the set's lock.
            int64_t victim = -1;
            uint64_t victimWord = 0;
            {
                std::lock_guard<std::mutex> lk(setLocks_[set % kLocks]);
                bool present = false;
                uint64_t oldest = ~uint64_t(0);
                for (uint32_t w = 0; w < assoc_; ++w) {
                    const uint64_t word = words[w].load(std::memory_order_acquire);
                    if ((word & kTagMask) == tag) {
                        present = true;
                        break;
                    }
                    if (word & (kCountMask | kLoading)) continue;  // pinned or loading
                    const uint64_t st = (word & kTagMask) == 0
                                            ? 0
                                            : stamps_[first + w].load(std::memory_order_relaxed) + 1;
                    if (st < oldest) {
                        oldest = st;
                        victim = int64_t(first + w);
                        victimWord = word;
                    }
                }
                if (!present && victim >= 0) {
                    if (!wordOf(uint32_t(victim)).compare_exchange_strong(
                            victimWord, tag | kLoading | 1, std::memory_order_acq_rel))
                        victim = -1;  // pinned meanwhile: look again
                } else if (present) {
                    victim = -2;
                }
            }
            if (victim >= 0) {
                if ((victimWord & kTagMask) != 0) replacements_.fetch_add(1, std::memory_order_relaxed);
                std::atomic<uint64_t>& vw = wordOf(uint32_t(victim));
                uint8_t* dst = cache_ + uint64_t(victim) * brickBytes_;
                Status st = fetchBrick(b, dst);
                stamps_[victim].store(2 * (clock_.fetch_add(1, std::memory_order_relaxed) + 1),
                                      std::memory_order_relaxed);
                if (st.ok()) {
                    vw.fetch_and(~kLoading, std::memory_order_release);
                } else {
                    // Counted before the zeros are read (read_mark.h). The slot keeps no tag:
                    // our one pin holds it until release empties it, and the next acquire of b
                    // fails again instead of hitting a stand-in. Nobody else may touch the
                    // word while it is loading, so a plain store of "no tag, one pin" is safe.
                    recordFailure(st.message());
                    std::memset(dst, 0, brickBytes_);
                    vw.store(1, std::memory_order_release);
                }
                if (counters) ++counters->misses;
                missLatency_.record(nowNs() - t0);
                return {dst, uint32_t(victim)};
            }
            if (victim == -1 && !countedWait) {
                slotWaits_.fetch_add(1, std::memory_order_relaxed);
                countedWait = true;
            }
        }
        // 3. Every way pinned, or the brick is being loaded: wait, bounded.
        if (nowNs() > deadline) {
            recordFailure("brick " + std::to_string(b) + " (owned by rank " +
                          std::to_string(owners_.owner(b)) +
                          "): every cache way of its set stayed in use for " +
                          std::to_string(config_.fetchTimeout.count()) + " ms");
            if (counters) ++counters->misses;
            return {zeroBrick_, kResidentSlot};
        }
        if (spins > 16) std::this_thread::yield();
    }
}

Status ObjectDsm::fetchBrick(uint64_t b, uint8_t* dst) {
    const int owner = owners_.owner(b);
    const bool known = owner >= 0 && owner < transport_.size();
    Status st;
    if (known && ownerFailed_[size_t(owner)].load(std::memory_order_acquire)) {
        st = fail("rank ", owner, " failed an earlier request and is no longer asked");
    } else {
        st = transport_.fetch(owner, b * brickBytes_, dst, brickBytes_, config_.fetchTimeout);
        if (st.ok()) {
            fetches_.fetch_add(1, std::memory_order_relaxed);
            fetchedBytes_.fetch_add(brickBytes_, std::memory_order_relaxed);
            return {};
        }
        if (known) ownerFailed_[size_t(owner)].store(true, std::memory_order_release);
    }
    std::string why = st.message();
    if (config_.fallbackToSource && source_ && source_->anyNodeCanFill()) {
        Status fb = source_->fillBrick(b, dst);
        if (fb.ok()) {
            if (fallbackFills_.fetch_add(1, std::memory_order_relaxed) == 0)
                std::fprintf(stderr,
                             "vmdsm: rank %d: brick %llu owned by rank %d: %s; filling from %s "
                             "instead\n",
                             rank_, (unsigned long long)b, owner, why.c_str(),
                             source_->describe().c_str());
            return {};
        }
        why += "; fallback to " + source_->describe() + " failed too: " + fb.message();
    }
    return fail("brick ", b, " owned by rank ", owner, " cannot be fetched: ", why);
}

void ObjectDsm::recordFailure(const std::string& why) {
    failures_.fetch_add(1, std::memory_order_relaxed);
    failureSeq_.fetch_add(1, std::memory_order_seq_cst);
    bool first = false;
    {
        std::lock_guard<std::mutex> lk(mu_);
        if (error_.empty()) {
            error_ = "object DSM on rank " + std::to_string(rank_) + ": " + why;
            first = true;
        }
    }
    failed_.store(true, std::memory_order_release);
    if (first && config_.onError) config_.onError(Error{error_});
}

Result<const uint8_t*> ObjectDsm::serve(uint64_t offset, uint64_t n) const {
    const uint64_t b = offset / brickBytes_;
    if (b >= layout_.numBricks() || n == 0 || n > brickBytes_ - (offset - b * brickBytes_))
        return fail("range ", offset, "+", n, " is not inside one brick");
    if (!owners_.owns(rank_, b))
        return fail("brick ", b, " is owned by rank ", owners_.owner(b), ", not ", rank_);
    return static_cast<const uint8_t*>(resident_ + owners_.localIndex(b) * brickBytes_ +
                                       (offset - b * brickBytes_));
}

Status ObjectDsm::status() const {
    if (!failed_.load(std::memory_order_acquire)) return {};
    std::lock_guard<std::mutex> lk(mu_);
    return Error{error_};
}

void ObjectDsm::addCounters(const AccessCounters& c) {
    std::lock_guard<std::mutex> lk(mu_);
    counters_.add(c);
}

ObjectDsmStats ObjectDsm::stats() const {
    ObjectDsmStats s;
    {
        std::lock_guard<std::mutex> lk(mu_);
        s.access = counters_;
    }
    s.fetches = fetches_.load();
    s.fetchedBytes = fetchedBytes_.load();
    s.replacements = replacements_.load();
    s.slotWaits = slotWaits_.load();
    s.fallbackFills = fallbackFills_.load();
    s.failures = failures_.load();
    s.slots = numSlots_;
    s.sets = numSets_;
    return s;
}

void ObjectDsm::resetStats() {
    {
        std::lock_guard<std::mutex> lk(mu_);
        counters_ = {};
    }
    fetches_ = 0;
    fetchedBytes_ = 0;
    replacements_ = 0;
    slotWaits_ = 0;
    fallbackFills_ = 0;
    missLatency_.reset();
}

Status ObjectDsm::reload(const BrickSource& source) {
    const volume::BrickLayout& l = source.layout();
    if (l.bytesPerBrick() != brickBytes_ || l.numBricks() != layout_.numBricks())
        return fail("object DSM reload on rank ", rank_, ": ", source.describe(),
                    " has another layout than the volume");
    for (uint64_t i = 0; i < numSets_ * setStride_; ++i) {
        const uint64_t w = words_[i].load(std::memory_order_acquire);
        if ((w & kCountMask) != 0 || (w & kLoading))
            return fail("object DSM reload on rank ", rank_, ": a cache slot is ",
                        (w & kLoading) ? "loading" : "pinned", "; reload only between frames");
    }
    clearCache();
    const std::vector<uint64_t> owned = owners_.ownedBricks(rank_);
    if (!owned.empty()) {
        Status filled = fillBricksParallel(source, owned, resident_, true, config_.fillThreads);
        if (!filled.ok()) {
            recordFailure("refilling the resident set from " + filled.message());
            return status();
        }
    }
    source_ = &source;
    return {};
}

void ObjectDsm::clearCache() {
    for (uint64_t i = 0; i < numSets_ * setStride_; ++i) words_[i].store(0, std::memory_order_release);
}

}  // namespace vmdsm::dsm
