// Harness: the TIFF importer (libtiff): a multi-page file, decoded page by page (import_harness.h).
#include "import_harness.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    vmdsm::fuzz::importBytes("in.tif", data, size,
                             [](const std::string& p) { return vmdsm::volume::importTiff(p); });
    return 0;
}
