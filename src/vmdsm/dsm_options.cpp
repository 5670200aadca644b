#include "vmdsm/dsm_options.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "base/format.h"

namespace vmdsm::dsm {

std::string_view modeName(DsmMode m) {
    switch (m) {
        case DsmMode::kPage: return "page";
        case DsmMode::kObject: return "object";
        case DsmMode::kReplicated: return "replicated";
    }
    return "?";
}

std::string_view accessName(AccessPattern a) {
    switch (a) {
        case AccessPattern::kOne: return "1";
        case AccessPattern::kEight: return "8";
        case AccessPattern::kMany: return "many";
    }
    return "?";
}

// The flag parsers' names for base/format.h's, which hold the one copy of each.
Result<uint64_t> parseByteSize(std::string_view text) { return base::parseBytes(text); }

std::string formatBytes(uint64_t b) { return base::formatBytesExact(b); }

Status DsmOptions::validate() const {
    if (unitBytes != 4096 && unitBytes != 32768)
        return fail("--page must be 4k or 32k (got ", unitBytes, " bytes)");
    if (assoc < 1 || assoc > 64) return fail("--assoc ", assoc, " outside 1..64");
    if (cacheBytes < 4096) return fail("--cache-bytes ", cacheBytes, " is below one 4 KiB page");
    if (faultHandlers < 1 || faultHandlers > 64)
        return fail("--fault-handlers ", faultHandlers, " outside 1..64");
    if (fetchTimeout.count() < 1) return fail("--fetch-timeout-ms must be at least 1");
    return {};
}

Status DsmOptions::validateFor(const volume::BrickLayout& layout) const {
    VMDSM_TRY(validate());
    const uint64_t bpb = layout.bytesPerBrick();
    if (mode == DsmMode::kPage) {
        if (bpb % unitBytes != 0)
            return fail("--page ", formatBytes(unitBytes), " does not divide the ",
                        formatBytes(bpb), " level-3 brick of this volume");
        if (cacheBytes < unitBytes)
            return fail("--cache-bytes ", cacheBytes, " is smaller than one ",
                        formatBytes(unitBytes), " unit");
    }
    if (mode == DsmMode::kObject && cacheBytes < bpb * assoc)
        return fail("--cache-bytes ", cacheBytes, " is smaller than one set of ", assoc, " brick",
                    assoc > 1 ? "s" : "", " of ", formatBytes(bpb));
    return {};
}

PageDsmConfig DsmOptions::pageConfig() const {
    PageDsmConfig c;
    c.unitBytes = unitBytes;
    c.cacheBytes = cacheBytes;
    c.resolve = resolve;
    c.handlerThreads = faultHandlers;
    c.handlerCpus = handlerCpus;
    c.fetchTimeout = fetchTimeout;
    c.fallbackToSource = fallbackToSource;
    return c;
}

ObjectDsmConfig DsmOptions::objectConfig() const {
    ObjectDsmConfig c;
    c.cacheBytes = cacheBytes;
    c.assoc = assoc;
    c.fetchTimeout = fetchTimeout;
    c.fallbackToSource = fallbackToSource;
    return c;
}

std::string DsmOptions::describe() const {
    std::string s(modeName(mode));
    if (mode == DsmMode::kPage)
        s += std::string(" ") + (unitBytes == 4096 ? "4k" : "32k") +
             (resolve == PageDsmConfig::Resolve::kCopy ? " copy" : " continue") +
             " cache=" + formatBytes(cacheBytes);
    if (mode == DsmMode::kObject)
        s += " assoc=" + std::to_string(assoc) + " access=" + std::string(accessName(access)) +
             " cache=" + formatBytes(cacheBytes);
    if (mode != DsmMode::kReplicated)
        s += std::string(" ownership=") + std::string(ownershipName(ownership));
    return s;
}

}  // namespace vmdsm::dsm
