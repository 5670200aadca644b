// The old spellings of renamed command-line options, kept for one release (docs/cli.md lists
// them). An alias is an ordinary CLI11 option bound to the same variable as the new name; this
// marks it: listed under "Deprecated" in --help as "deprecated: use NEW", and when it is used the
// program prints one line on stderr naming the new spelling (never stdout, which may carry JSON
// or CSV). Main thread only, while the command line is being set up and parsed.
#pragma once

#include <string>

#include <CLI/CLI.hpp>

namespace vmdsm::app {

// Marks `alias` (of subcommand `command`, e.g. "render") as the deprecated spelling of
// `replacement` (e.g. "--repeat"); returns `alias`.
CLI::Option* deprecateAlias(CLI::Option* alias, const std::string& command,
                            const std::string& replacement);

// The line printed when a deprecated alias is used (without the newline), for the tests:
// "vmdsm render: warning: --frames is deprecated, use --repeat (the old spelling is removed in
// the next release)".
std::string deprecationNote(const std::string& command, const std::string& alias,
                            const std::string& replacement);

}  // namespace vmdsm::app
