// Harness: the MRC/CCP4 importer (import_harness.h): the 1024-byte header, extended header and
// data, plain or gzip.
#include "import_harness.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    vmdsm::fuzz::importBytes("in.mrc", data, size,
                             [](const std::string& p) { return vmdsm::volume::importMrc(p); });
    return 0;
}
