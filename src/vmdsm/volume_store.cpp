#include "vmdsm/volume_store.h"

#include <cstdio>

namespace vmdsm::dsm {

Result<std::unique_ptr<VolumeStore>> VolumeStore::create(const DsmOptions& options,
                                                         const StoreContext& ctx) {
    if (!ctx.layout) return fail("volume store: no layout");
    VMDSM_TRY(options.validateFor(*ctx.layout));
    std::unique_ptr<VolumeStore> s(new VolumeStore(options, *ctx.layout));
    if (options.mode == DsmMode::kReplicated) {
        if (!ctx.source) return fail("replicated store: every node needs a brick source (a file or a generator)");
        auto r = ReplicatedStore::create(*ctx.source);
        if (!r) return r.error();
        s->replicated_ = std::move(r.value());
        return s;
    }
    if (!ctx.transport) return fail("volume store: --dsm ", modeName(options.mode), " needs a transport");
    auto map = OwnershipMap::create(options.ownership, ctx.layout->numBricks(), ctx.owners,
                                    ctx.firstOwner);
    if (!map) return map.error();
    s->owners_ = std::move(map.value());
    if (options.mode == DsmMode::kPage) {
        PageDsmConfig c = options.pageConfig();
        c.onError = ctx.onError;
        auto p = PageDsm::create(*ctx.layout, *s->owners_, ctx.rank, ctx.source, *ctx.transport, c);
        if (!p) return p.error();
        s->page_ = std::move(p.value());
    } else {
        ObjectDsmConfig c = options.objectConfig();
        c.onError = ctx.onError;
        auto o = ObjectDsm::create(*ctx.layout, *s->owners_, ctx.rank, ctx.source, *ctx.transport, c);
        if (!o) return o.error();
        s->object_ = std::move(o.value());
    }
    return s;
}

const uint8_t* VolumeStore::data() const {
    if (page_) return page_->data();
    if (replicated_) return replicated_->data();
    return nullptr;
}

Status VolumeStore::reload(const BrickSource& source) {
    if (page_) return page_->reload(source);
    if (object_) return object_->reload(source);
    if (replicated_) return replicated_->reload(source);
    return fail("volume store: nothing to reload");
}

Status VolumeStore::status() const {
    if (page_) return page_->status();
    if (object_) return object_->status();
    return {};
}

ReadMark VolumeStore::readMark() const {
    if (page_) return page_->readMark();
    if (object_) return object_->readMark();
    return {};
}

bool VolumeStore::readsClean(const ReadMark& mark) const {
    if (page_) return page_->readsClean(mark);
    if (object_) return object_->readsClean(mark);
    return true;
}

nlohmann::json VolumeStore::statsJson() const {
    nlohmann::json j;
    j["mode"] = std::string(modeName(options_.mode));
    j["options"] = options_.describe();
    if (page_) {
        const PageDsmStats s = page_->stats();
        const LatencyHistogram& h = page_->faultLatency();
        j["faults"] = s.faults;
        j["duplicate_faults"] = s.duplicateFaults;
        j["fetches"] = s.fetches;
        j["fetched_bytes"] = s.fetchedBytes;
        j["fallback_fills"] = s.fallbackFills;
        j["evictions"] = s.evictions;
        j["evicted_bytes"] = s.evictedBytes;
        j["failures"] = s.failures;
        j["cached_bytes"] = s.cachedBytes;
        j["owned_bytes"] = s.ownedBytes;
        j["fault_us_mean"] = h.meanNs() / 1e3;
        j["fault_us_p50"] = double(h.percentileNs(0.5)) / 1e3;
        j["fault_us_p99"] = double(h.percentileNs(0.99)) / 1e3;
    }
    if (object_) {
        const ObjectDsmStats s = object_->stats();
        const LatencyHistogram& h = object_->missLatency();
        j["accesses"] = s.access.acquires;
        j["resident"] = s.access.resident;
        j["hits"] = s.access.hits;
        j["misses"] = s.access.misses;
        j["hit_rate"] = s.hitRate();
        j["fetches"] = s.fetches;
        j["fetched_bytes"] = s.fetchedBytes;
        j["replacements"] = s.replacements;
        j["slot_waits"] = s.slotWaits;
        j["fallback_fills"] = s.fallbackFills;
        j["failures"] = s.failures;
        j["miss_us_mean"] = h.meanNs() / 1e3;
        j["miss_us_p50"] = double(h.percentileNs(0.5)) / 1e3;
        j["miss_us_p99"] = double(h.percentileNs(0.99)) / 1e3;
    }
    return j;
}

std::string VolumeStore::statsSummary() const {
    char buf[320];
    if (page_) {
        const PageDsmStats s = page_->stats();
        std::snprintf(buf, sizeof buf,
                      "page DSM: %llu faults (%llu duplicate), %llu fetches (%s), %llu evictions, "
                      "%llu fallback fills, %llu failures; fault %s",
                      (unsigned long long)s.faults, (unsigned long long)s.duplicateFaults,
                      (unsigned long long)s.fetches, formatBytes(s.fetchedBytes).c_str(),
                      (unsigned long long)s.evictions, (unsigned long long)s.fallbackFills,
                      (unsigned long long)s.failures, page_->faultLatency().summary().c_str());
        return buf;
    }
    if (object_) {
        const ObjectDsmStats s = object_->stats();
        std::snprintf(buf, sizeof buf,
                      "object DSM: %llu accesses, hit rate %.2f %%, %llu misses, %llu fetches "
                      "(%s), %llu fallback fills, %llu failures; miss %s",
                      (unsigned long long)s.access.acquires, 100.0 * s.hitRate(),
                      (unsigned long long)s.access.misses, (unsigned long long)s.fetches,
                      formatBytes(s.fetchedBytes).c_str(), (unsigned long long)s.fallbackFills,
                      (unsigned long long)s.failures, object_->missLatency().summary().c_str());
        return buf;
    }
    return "replicated store: " + formatBytes(replicated_ ? replicated_->bytes() : 0);
}

void VolumeStore::resetStats() {
    if (page_) page_->resetStats();
    if (object_) object_->resetStats();
}

}  // namespace vmdsm::dsm
