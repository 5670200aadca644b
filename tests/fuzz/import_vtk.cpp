// Harness: the VTK legacy importer: STRUCTURED_POINTS, BINARY or ASCII scalars (import_harness.h).
#include "import_harness.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    vmdsm::fuzz::importBytes("in.vtk", data, size,
                             [](const std::string& p) { return vmdsm::volume::importVtk(p); });
    return 0;
}
