// say(): a run's progress and end-of-run lines on stderr (`vmdsm: ...`, `vmdsm worker: ...`),
// silent when the run is quiet (RunOptions::quiet). Any thread; one fprintf per line.
#pragma once

#include <cstdio>
#include <string>

namespace vmdsm::cluster {

// `fmt` has one %s, for `s`.
inline void say(bool quiet, const char* fmt, const std::string& s) {
    if (!quiet) std::fprintf(stderr, fmt, s.c_str());
}

}  // namespace vmdsm::cluster
