cmake_minimum_required(VERSION 3.25)
project(vmdsm VERSION 0.1.0 LANGUAGES C CXX)

# One target per folder of src/ (see docs/design.md, "Layout"); a folder depends only on
# folders before it in: base -> volume -> net -> vmdsm -> render -> cluster -> viewer -> app ->
# python (the module `import vmdsm`, optional: VMDSM_PYTHON, cmake/Python.cmake).
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(VMDSM_WERROR "Treat warnings as errors (CI)" OFF)
option(VMDSM_BUILD_TESTS "Build the GoogleTest suites" ON)
option(VMDSM_BUILD_BENCH "Build the benchmark programs of bench/" ON)
# CI's sanitizer pass builds only the libraries up to render and their unit tests: the programs
# (cluster, viewer, app) and their multi-process tests run once, in the release build.
option(VMDSM_LIBRARIES_ONLY "Build only base..render and their unit tests (no programs)" OFF)
set(vmdsm_folders base volume net vmdsm render cluster viewer app python)
set(vmdsm_test_folders ${vmdsm_folders} mpi)
if(VMDSM_LIBRARIES_ONLY)
  # src/app stops after its DSM-flags library (vmdsm_dsm_cli), which vmdsm_tests links.
  set(vmdsm_folders base volume net vmdsm render app)
  set(vmdsm_test_folders base volume net vmdsm render)
  set(VMDSM_BUILD_BENCH OFF)
endif()

# libFuzzer harnesses (tests/fuzz, docs/reliability.md "Fuzzing"): every target is compiled with
# coverage instrumentation and each harness is linked with libFuzzer. Meant for the asan preset,
# so the harnesses and the unit tests share one tree.
option(VMDSM_FUZZ "Build the libFuzzer harnesses of tests/fuzz (needs clang)" OFF)
if(VMDSM_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "VMDSM_FUZZ=ON needs clang (libFuzzer), but the C++ compiler is "
            "${CMAKE_CXX_COMPILER_ID}: configure a fresh build directory with "
            "-DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

include(cmake/Dependencies.cmake)
include(cmake/Warnings.cmake)

enable_testing()

# Folders are added in dependency order; a folder that does not exist yet is skipped so the
# tree builds while pieces are under way.
foreach(dir ${vmdsm_folders})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/src/${dir}/CMakeLists.txt)
    add_subdirectory(src/${dir})
  endif()
endforeach()
# The DSM micro-benchmarks are a library that the `vmdsm bench-dsm` subcommand links, so they are
# built whatever VMDSM_BUILD_BENCH says (bench/dsm/dsm_bench.h).
if(NOT VMDSM_LIBRARIES_ONLY)
  add_subdirectory(bench/dsm)
endif()

if(VMDSM_BUILD_TESTS)
  # The test programs' own files at -O1 in Release: the libraries they test stay at -O3, and the
  # tests' template-heavy files (renderer instantiations, gtest) compile in half the time, which
  # is most of CI's build. x86-64-v2 has no FMA, so no contraction differs between the levels.
  get_directory_property(vmdsm_options_before_tests COMPILE_OPTIONS)
  add_compile_options($<$<CONFIG:Release>:-O1>)
  add_subdirectory(tests/testutil)  # vmdsm_testutil, linked by every test binary
  foreach(dir ${vmdsm_test_folders})
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/tests/${dir}/CMakeLists.txt)
      add_subdirectory(tests/${dir})
    endif()
  endforeach()
# bench/ (below) is measured: back to the build type's own level.
  set_directory_properties(PROPERTIES COMPILE_OPTIONS "${vmdsm_options_before_tests}")
endif()

if(VMDSM_FUZZ OR VMDSM_BUILD_TESTS)
  add_subdirectory(tests/fuzz)  # libFuzzer harnesses, or replays of their corpora (see there)
endif()

if(VMDSM_BUILD_BENCH AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()
