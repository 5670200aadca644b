// Harness: the NRRD importer (import_harness.h): an attached header and its raw, gzip or ascii
// data.
#include "import_harness.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    vmdsm::fuzz::importBytes("in.nrrd", data, size,
                             [](const std::string& p) { return vmdsm::volume::importNrrd(p); });
    return 0;
}
