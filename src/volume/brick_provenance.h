// The provenance block a bricked dataset's header carries (volume_header.h, DatasetInfo::
// provenance): where the data came from (absolute paths, format, the importer's description),
// when it was bricked, how (threads, memory bound and plan), and whatever the caller adds (the
// command line). Strings in the header must be UTF-8, so bytes that are not become '?'.
// Pure functions; any thread.
#pragma once

#include <nlohmann/json.hpp>

#include "volume/brick_memory_plan.h"
#include "volume/importers/import_source.h"

namespace vmdsm::volume {

struct BrickerOptions;

// The provenance for bricking `src` with `options` under `plan` on `threads` workers, sanitized.
nlohmann::json brickProvenance(const ImportSource& src, const BrickerOptions& options,
                               const MemoryPlan& plan, unsigned threads);

// `j` with every string (keys included) made valid UTF-8: invalid bytes and control characters
// become '?', tabs and newlines a space.
nlohmann::json sanitizeUtf8(const nlohmann::json& j);

}  // namespace vmdsm::volume
