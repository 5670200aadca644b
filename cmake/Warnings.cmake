# vmdsm_warnings: an interface target every project target links to.
add_library(vmdsm_warnings INTERFACE)
target_compile_options(vmdsm_warnings INTERFACE -Wall -Wextra -Wshadow -Wno-missing-field-initializers)
if(VMDSM_WERROR)
  target_compile_options(vmdsm_warnings INTERFACE -Werror)
endif()

# vmdsm_add_test(NAME src...): one GoogleTest binary per folder, registered with CTest, linked
# with the shared test helpers (tests/testutil).
function(vmdsm_add_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE GTest::gtest GTest::gtest_main vmdsm_testutil vmdsm_warnings)
  target_compile_definitions(${name} PRIVATE
    VMDSM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    VMDSM_DATASETS_DIR="${PROJECT_SOURCE_DIR}/../shared/datasets")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endfunction()
