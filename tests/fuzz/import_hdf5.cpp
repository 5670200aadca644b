// Harness: the HDF5 importer (the HDF5 C library, import_harness.h): the file's only 3-D dataset,
// read by hyperslabs of z-planes. Every HDF5 identifier the importer and its decoder open must be
// closed again (the library's own leaks on corrupt files are suppressed, lsan.supp).
#include <hdf5.h>

#include "import_harness.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    vmdsm::fuzz::importBytes("in.h5", data, size,
                             [](const std::string& p) { return vmdsm::volume::importHdf5(p); });
    if (H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL) != 0) std::abort();
    return 0;
}
