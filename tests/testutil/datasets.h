// The real datasets in ../shared/datasets (docs/design.md, "Data"): where they are, and the skip
// for a test whose dataset is absent. Any thread.
#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

namespace vmdsm::testutil {

// The folder of real datasets: $VMDSM_DATASETS_DIR if set, else ../shared/datasets beside the
// source tree (fixed when the tests are configured).
std::string datasetsDir();
// datasetsDir() + "/" + rel, e.g. datasetPath("bonsai_ct_uint8/bonsai.nii.gz").
std::string datasetPath(const std::string& rel);

}  // namespace vmdsm::testutil

// Skips the running test, with the reason, when `path` does not exist.
#define VMDSM_REQUIRE_DATASET(path)                                                           \
    do {                                                                                      \
        if (!std::filesystem::exists(path))                                                   \
            GTEST_SKIP() << "dataset " << (path) << " is absent (set VMDSM_DATASETS_DIR to "  \
                         << "the folder of the shared datasets to run this test)";            \
    } while (0)
