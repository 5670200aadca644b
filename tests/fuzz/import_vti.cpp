// Harness: the VTK XML ImageData importer (expat, import_harness.h): inline, base64 or appended
// arrays, zlib blocks.
#include "import_harness.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    vmdsm::fuzz::importBytes("in.vti", data, size,
                             [](const std::string& p) { return vmdsm::volume::importVtkXml(p); });
    return 0;
}
