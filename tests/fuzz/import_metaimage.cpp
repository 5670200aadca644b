// Harness: the MetaImage importer (import_harness.h): an .mha header, its data LOCAL or in a
// file beside it.
#include "import_harness.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    vmdsm::fuzz::importBytes("in.mha", data, size,
                             [](const std::string& p) { return vmdsm::volume::importMetaImage(p); });
    return 0;
}
