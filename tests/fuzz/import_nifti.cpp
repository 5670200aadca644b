// Harness: the NIfTI-1 importer (import_harness.h): a single .nii (plain or gzip), or, when the
// header's magic is "ni1", an .hdr/.img pair (the same bytes in both files).
#include <cstring>

#include "import_harness.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const bool pair = size >= 348 && std::memcmp(data + 344, "ni1", 4) == 0;
    if (pair) vmdsm::fuzz::writeScratch("in.img", data, size);
    vmdsm::fuzz::importBytes(pair ? "in.hdr" : "in.nii", data, size,
                             [](const std::string& p) { return vmdsm::volume::importNifti(p); });
    return 0;
}
