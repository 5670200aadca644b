#include "app/dsm_cli.h"

#include <cctype>
#include <cstdlib>
#include <string>
#include <utility>
#include <vector>

namespace vmdsm::app {

using dsm::AccessPattern;
using dsm::DsmMode;
using dsm::DsmOptions;
using dsm::OwnershipKind;
using dsm::PageDsmConfig;

namespace {

// A string option that must be one of `choices` (case-insensitive); only the names are accepted
// (CLI11's CheckedTransformer would also take the enum's number).
template <typename T>
void enumOption(CLI::App& cmd, const std::string& name, T& target,
                std::vector<std::pair<std::string, T>> choices, const std::string& help,
                const std::string& group) {
    std::string names;
    for (auto& c : choices) names += (names.empty() ? "" : "|") + c.first;
    cmd.add_option_function<std::string>(
           name,
           [&target, choices, name, names](const std::string& v) {
               std::string lower = v;
               for (char& ch : lower) ch = char(std::tolower(static_cast<unsigned char>(ch)));
               for (auto& c : choices)
                   if (c.first == lower) {
                       target = c.second;
                       return;
                   }
               throw CLI::ValidationError(name, "'" + v + "' is not one of " + names);
           },
           help)
        ->type_name(names)
        ->group(group);
}

}  // namespace

void addDsmOptions(CLI::App& cmd, DsmOptions& o) {
    const std::string g = "Distributed shared memory";
    enumOption<DsmMode>(cmd, "--dsm", o.mode,
                        {{"page", DsmMode::kPage},
                         {"object", DsmMode::kObject},
                         {"replicated", DsmMode::kReplicated}},
                        "How the volume is held: page (userfaultfd page DSM), object (the paper's "
                        "DataServer), replicated (whole copy per node)",
                        g);
    enumOption<uint64_t>(cmd, "--page", o.unitBytes,
                         {{"4k", 4096}, {"32k", 32768}, {"4096", 4096}, {"32768", 32768}},
                         "Page-DSM unit fetched per fault: 4k (the faulting page) or 32k (the "
                         "whole 32 KiB brick)",
                         g);
    enumOption<PageDsmConfig::Resolve>(
        cmd, "--page-resolve", o.resolve,
        {{"copy", PageDsmConfig::Resolve::kCopy}, {"continue", PageDsmConfig::Resolve::kContinue}},
        "Page-DSM fill path: copy (UFFDIO_COPY) or continue (memfd alias + UFFDIO_CONTINUE)", g);
    cmd.add_option_function<std::string>(
           "--cache-bytes",
           [&o](const std::string& s) {
               auto v = dsm::parseByteSize(s);
               if (!v) throw CLI::ValidationError("--cache-bytes", v.message());
               o.cacheBytes = *v;
           },
           "Budget for remote data per node (e.g. 64M, 1G; default 256M)")
        ->group(g);
    cmd.add_option("--assoc", o.assoc, "Object-DSM associativity: 1 (direct-mapped), 4, 8, 12, 16")
        ->check(CLI::Range(1, 64))
        ->group(g);
    enumOption<AccessPattern>(cmd, "--access", o.access,
                              {{"1", AccessPattern::kOne},
                               {"8", AccessPattern::kEight},
                               {"many", AccessPattern::kMany}},
                              "Object-DSM access pattern: 1 (per voxel corner), 8 (per cell), "
                              "many (per brick of a macrocell ray segment)",
                              g);
    enumOption<OwnershipKind>(cmd, "--ownership", o.ownership,
                              {{"round-robin", OwnershipKind::kRoundRobin},
                               {"rr", OwnershipKind::kRoundRobin},
                               {"slab", OwnershipKind::kSlab}},
                              "Brick ownership: round-robin or slab", g);
    cmd.add_option("--fault-handlers", o.faultHandlers, "Page-DSM fault-handler threads")
        ->check(CLI::Range(1, 64))
        ->group(g);
    cmd.add_option_function<std::string>(
           "--handler-cpus",
           [&o](const std::string& s) {
               o.handlerCpus.clear();
               if (s == "none" || s.empty()) return;
               size_t p = 0;
               while (p <= s.size()) {
                   size_t q = s.find(',', p);
                   if (q == std::string::npos) q = s.size();
                   const std::string item = s.substr(p, q - p);
                   char* end = nullptr;
                   long v = std::strtol(item.c_str(), &end, 10);
                   if (item.empty() || *end != '\0' || v < 0 || v > 4095)
                       throw CLI::ValidationError("--handler-cpus",
                                                  "'" + s + "' is not a CPU list such as 0,1");
                   o.handlerCpus.push_back(int(v));
                   p = q + 1;
               }
           },
           "Pin page-DSM fault handler i to CPU list[i % n] (e.g. 0,1), or none")
        ->group(g);
    cmd.add_option_function<int>(
           "--fetch-timeout-ms", [&o](int v) { o.fetchTimeout = std::chrono::milliseconds(v); },
           "How long a fault or miss waits for the owner before falling back or failing")
        ->check(CLI::Range(1, 3600000))
        ->group(g);
    cmd.add_flag_function(
           "--no-fallback", [&o](int64_t) { o.fallbackToSource = false; },
           "Never fill a brick from the file/generator when its owner fails; report the error")
        ->group(g);
}

}  // namespace vmdsm::app
