// The DSM flags of every subcommand that holds a volume (`vmdsm render`, `session`, `view`,
// `worker`, ...): --dsm, --page, --page-resolve, --cache-bytes, --assoc, --access, --ownership,
// --fault-handlers, --handler-cpus, --fetch-timeout-ms, --no-fallback, written into a
// dsm::DsmOptions (src/vmdsm/dsm_options.h says what each one means).
//
// Built as the small library vmdsm_dsm_cli (src/app/CMakeLists.txt), not into the program only,
// because test programs (tests/vmdsm, tests/cluster/dsm_node.cpp) parse DSM flags exactly as the
// program does. Main thread only, at start-up.
#pragma once

#include <CLI/CLI.hpp>

#include "vmdsm/dsm_options.h"

namespace vmdsm::app {

// Registers the flags on `cmd`, writing into `o` (which must outlive parsing).
void addDsmOptions(CLI::App& cmd, dsm::DsmOptions& o);

}  // namespace vmdsm::app
