#include "base/resident_memory.h"

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "base/errno_text.h"

namespace vmdsm::base {

Result<ResidentMemory> residentMemory() {
    std::FILE* f = std::fopen("/proc/self/status", "re");
    if (!f) return fail("reading /proc/self/status: ", errnoText(errno));
    ResidentMemory m;
    struct Field {
        const char* name;
        uint64_t* out;
    } fields[] = {{"VmHWM:", &m.peakBytes},
                  {"VmRSS:", &m.bytes},
                  {"RssAnon:", &m.anonBytes},
                  {"RssFile:", &m.fileBytes},
                  {"RssShmem:", &m.shmemBytes}};
    char line[256];
    int found = 0;
    while (std::fgets(line, sizeof line, f)) {
        for (const Field& fd : fields) {
            const size_t n = std::strlen(fd.name);
            if (std::strncmp(line, fd.name, n) != 0) continue;
            unsigned long long kib = 0;
            if (std::sscanf(line + n, "%llu", &kib) == 1) {
                *fd.out = uint64_t(kib) * 1024;  // the kernel writes "kB", meaning KiB
                ++found;
            }
        }
    }
    std::fclose(f);
    if (found < 2) return fail("/proc/self/status has no VmHWM/VmRSS lines");
    return m;
}

}  // namespace vmdsm::base
