// Helpers shared by the libFuzzer harnesses of tests/fuzz (docs/reliability.md, "Fuzzing").
//
// Importers read paths, not memory, so a harness writes each input to a scratch file on tmpfs:
// ScratchDir is a directory of this process's own under $TMPDIR (default /dev/shm), created on
// first use and removed with everything in it at a normal exit. libFuzzer ends a run that found
// something (a crash, a timeout) or was interrupted with _Exit, which runs no destructor, so
// tests/fuzz/run.sh points TMPDIR at a scratch directory of its own and removes that however the
// run ends. The directory is not named vmdsm*: the Ctrl-C tests look for shared memory of that
// name, and a fuzz run or a corpus replay (ctest) may be running beside them.
//
// One thread (libFuzzer calls a harness from one thread).
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

namespace vmdsm::fuzz {

class ScratchDir {
public:
    static const std::filesystem::path& get() {
        static ScratchDir dir;
        return dir.path_;
    }
    ~ScratchDir() {
        std::error_code ec;
        std::filesystem::remove_all(path_, ec);
    }

private:
    ScratchDir() {
        const char* t = std::getenv("TMPDIR");
        path_ = std::filesystem::path(t && *t ? t : "/dev/shm") /
                ("fuzz-scratch-" + std::to_string(::getpid()));
        std::filesystem::create_directories(path_);
    }
    std::filesystem::path path_;
};

// Writes `bytes` to the file `name` of the scratch directory (replacing it) and returns its path.
inline std::string writeScratch(std::string_view name, const uint8_t* data, size_t size) {
    const std::filesystem::path p = ScratchDir::get() / name;
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), std::streamsize(size));
    out.close();
    if (!out) std::abort();  // tmpfs full: a harness problem, not a finding
    return p.string();
}

inline std::string writeScratch(std::string_view name, std::string_view bytes) {
    return writeScratch(name, reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
}

}  // namespace vmdsm::fuzz
