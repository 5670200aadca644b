# vmdsm_testutil: helpers shared by the test binaries of several folders (every binary made by
# vmdsm_add_test links it): temporary directories and whole-file I/O (files.h), the shared
# datasets (datasets.h), SHA-256 through OpenSSL (sha256.h), running the built `vmdsm` program
# and other processes (programs.h), and the DSM tests' oracle field (oracle_field.h). Helpers
# that only one folder uses stay in that folder (tests/render/oracle.h, tests/viewer/fake_source.h,
# tests/volume/import_test_util.h's format writers, ...). Includes: "testutil/files.h".
file(GLOB VMDSM_TESTUTIL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(vmdsm_testutil STATIC ${VMDSM_TESTUTIL_SOURCES})
target_include_directories(vmdsm_testutil PUBLIC ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(vmdsm_testutil PUBLIC GTest::gtest Threads::Threads
  PRIVATE OpenSSL::Crypto vmdsm_warnings)
# Without the program (VMDSM_LIBRARIES_ONLY) the path is empty and vmdsmProgram() says so, so
# the tests that run it skip.
if(TARGET vmdsm)
  set(vmdsm_program "$<TARGET_FILE:vmdsm>")
else()
  set(vmdsm_program "")
endif()
target_compile_definitions(vmdsm_testutil PRIVATE
  VMDSM_DATASETS_DIR="${PROJECT_SOURCE_DIR}/../shared/datasets"
  VMDSM_PROGRAM_PATH="${vmdsm_program}")
