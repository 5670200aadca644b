// DsmOptions: how a run holds the volume, chosen on the command line of every subcommand that
// renders or benchmarks (`vmdsm render`, `vmdsm worker`, `vmdsm bench-dsm`, …):
//   --dsm page|object|replicated   page DSM (userfaultfd), the paper's object DSM, or a full copy
//   --page 4k|32k                  page-DSM unit fetched per fault (a page, or the whole brick)
//   --page-resolve copy|continue   page-DSM fill path (UFFDIO_COPY, or memfd + UFFDIO_CONTINUE)
//   --cache-bytes N[k|M|G]         budget for remote data (page units or object-DSM slots)
//   --assoc 1|4|8|12|16            object-DSM associativity (1 = direct-mapped)
//   --access 1|8|many              object-DSM access pattern (the paper's Table 2)
//   --ownership round-robin|slab   brick ownership map
//   --fault-handlers N, --handler-cpus LIST|none, --fetch-timeout-ms N, --no-fallback
// The flags themselves are registered by app::addDsmOptions (src/app/dsm_cli.h); this library
// knows no command line. docs/dsm.md explains each choice and its defaults. Plain value type.
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "vmdsm/object_dsm.h"
#include "vmdsm/ownership_map.h"
#include "vmdsm/page_dsm.h"

namespace vmdsm::dsm {

enum class DsmMode : uint8_t { kPage, kObject, kReplicated };
enum class AccessPattern : uint8_t { kOne, kEight, kMany };

std::string_view modeName(DsmMode m);
std::string_view accessName(AccessPattern a);
// "4096", "4k", "32K", "256M", "1G", "1.5G" → bytes (binary units).
Result<uint64_t> parseByteSize(std::string_view text);
std::string formatBytes(uint64_t bytes);  // "32 KiB", "256 MiB"

struct DsmOptions {
    DsmMode mode = DsmMode::kPage;
    uint64_t unitBytes = 32768;
    PageDsmConfig::Resolve resolve = PageDsmConfig::Resolve::kCopy;
    uint64_t cacheBytes = uint64_t(256) << 20;
    unsigned assoc = 1;
    AccessPattern access = AccessPattern::kMany;
    OwnershipKind ownership = OwnershipKind::kRoundRobin;
    unsigned faultHandlers = 1;
    std::vector<int> handlerCpus;  // empty: unpinned
    std::chrono::milliseconds fetchTimeout{5000};
    bool fallbackToSource = true;

    // Range checks that need no volume (unit 4k/32k, assoc 1..64, cache ≥ 4 KiB, …).
    Status validate() const;
    // Checks against the volume: the unit divides the brick, the budget holds one unit / set.
    Status validateFor(const volume::BrickLayout& layout) const;
    PageDsmConfig pageConfig() const;
    ObjectDsmConfig objectConfig() const;
    // "page 32k copy cache=256 MiB" / "object assoc=1 access=many cache=…" / "replicated".
    std::string describe() const;
};

}  // namespace vmdsm::dsm
