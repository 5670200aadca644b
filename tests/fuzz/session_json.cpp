// Harness: recorded session files (cluster/session.h parseSession: JSON lines, an array, or
// {"frames": [...]}, with the camera codec of render/view_json.h). An accepted session must be
// written back (toJsonLines) into text that parses to as many frames; subsample() runs over it.
// Every refusal is an error value; nothing may crash or leak.
#include <cstdint>
#include <cstdlib>
#include <string>

#include "cluster/session.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    using namespace vmdsm::cluster;
    auto s = parseSession(std::string(reinterpret_cast<const char*>(data), size), "fuzz.jsonl");
    if (!s) return 0;
    auto again = parseSession(toJsonLines(*s), "written.jsonl");
    if (!again || again->frames.size() != s->frames.size()) std::abort();
    (void)subsample(*s, 3, 10);
    return 0;
}
