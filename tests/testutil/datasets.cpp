#include "testutil/datasets.h"

#include <cstdlib>

namespace vmdsm::testutil {

std::string datasetsDir() {
    const char* env = std::getenv("VMDSM_DATASETS_DIR");
    return env && *env ? std::string(env) : std::string(VMDSM_DATASETS_DIR);
}

std::string datasetPath(const std::string& rel) { return datasetsDir() + "/" + rel; }

}  // namespace vmdsm::testutil
