// What `vmdsm --version` prints and how the program's exit status tells a usage error from a
// failure. Any thread.
#pragma once

#include <string>

namespace vmdsm::app {

// The exit status of a command line the program cannot parse (an unknown flag, a missing or
// malformed argument): 2, as for the shell's builtins and most Unix tools. A failure of the
// work itself (a file that cannot be read, a peer that never joins) exits 1.
inline constexpr int kUsageErrorExit = 2;

// "vmdsm 0.1.0 (git d397271)": the version of CMake's project() and the git revision the binary
// was built from ("unknown" when built outside a git checkout).
std::string versionString();

}  // namespace vmdsm::app
