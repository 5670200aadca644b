// Harness: the DICOM importer (DCMTK, import_harness.h): the input is the one slice file of a
// series directory, read for its header and decoded.
#include <filesystem>

#include "import_harness.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    static const std::string dir = [] {
        auto d = vmdsm::fuzz::ScratchDir::get() / "series";
        std::filesystem::create_directories(d);
        return d.string();
    }();
    vmdsm::fuzz::importBytes("series/slice.dcm", data, size, [](const std::string&) {
        return vmdsm::volume::importDicom(dir);
    });
    return 0;
}
