#include "app/version.h"

#include "app/version_info.h"  // generated at build time (cmake/VersionHeader.cmake)

namespace vmdsm::app {

std::string versionString() {
    return std::string("vmdsm ") + VMDSM_VERSION + " (git " + VMDSM_GIT_REVISION + ")";
}

}  // namespace vmdsm::app
