# The single `vmdsm` program: main.cpp plus one cmd_<name>.cpp per subcommand.
# The DSM flags (dsm_cli.h) are a library of their own, vmdsm_dsm_cli, because test programs
# parse DSM flags exactly as the program does. Every other file but main.cpp and version.cpp is
# the library vmdsm_app, so that a test program can run the same subcommands with a seam of its
# own (tests/cluster/dying_worker_node.cpp); the program is main.cpp and version.cpp linked
# with it.
add_library(vmdsm_dsm_cli ${CMAKE_CURRENT_SOURCE_DIR}/dsm_cli.cpp)
target_link_libraries(vmdsm_dsm_cli PUBLIC vmdsm_vmdsm CLI11::CLI11 PRIVATE vmdsm_warnings)
# CI's sanitizer pass (VMDSM_LIBRARIES_ONLY) builds no program: vmdsm_tests needs only the flags.
if(VMDSM_LIBRARIES_ONLY)
  return()
endif()

set(VMDSM_APP_MAIN ${CMAKE_CURRENT_SOURCE_DIR}/main.cpp ${CMAKE_CURRENT_SOURCE_DIR}/version.cpp)
file(GLOB VMDSM_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(REMOVE_ITEM VMDSM_APP_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/dsm_cli.cpp ${VMDSM_APP_MAIN}
  ${CMAKE_CURRENT_SOURCE_DIR}/mpi_bootstrap.cpp ${CMAKE_CURRENT_SOURCE_DIR}/mpi_bootstrap_none.cpp)
add_library(vmdsm_app STATIC ${VMDSM_APP_SOURCES})
# vmdsm_bench_dsm (bench/dsm): the micro-benchmarks behind `vmdsm bench-dsm`.
target_link_libraries(vmdsm_app PUBLIC vmdsm_volume vmdsm_dsm_cli vmdsm_bench_dsm CLI11::CLI11
  PRIVATE vmdsm_warnings)
# Link whichever folder libraries exist (they are added before app, in dependency order).
foreach(lib vmdsm_net vmdsm_vmdsm vmdsm_render vmdsm_cluster vmdsm_viewer)
  if(TARGET ${lib})
    target_link_libraries(vmdsm_app PUBLIC ${lib})
  endif()
endforeach()

# MPI, for the bootstrap under mpirun/mpiexec/srun only (cluster_bootstrap.h). Found through
# pkg-config, so that one build can hold a program per implementation: `vmdsm` links the first
# of Open MPI (Debian's default MPI) and MPICH that is installed, and a build with tests also
# gets `vmdsm-mpich` (or `vmdsm-openmpi`) for the other, which the MPI tests run under its own
# launcher. VMDSM_MPI=off builds without MPI: mpirun then needs --coordinator/--rendezvous.
set(VMDSM_MPI "auto" CACHE STRING "MPI for the bootstrap: auto, openmpi, mpich or off")
set_property(CACHE VMDSM_MPI PROPERTY STRINGS auto openmpi mpich off)
set(VMDSM_MPI_FLAVOURS)
if(NOT VMDSM_MPI STREQUAL "off")
  find_package(PkgConfig QUIET)
  if(PkgConfig_FOUND)
    pkg_check_modules(VMDSM_PC_OPENMPI QUIET IMPORTED_TARGET ompi-c)
    pkg_check_modules(VMDSM_PC_MPICH QUIET IMPORTED_TARGET mpich)
  endif()
  foreach(f openmpi mpich)
    string(TOUPPER ${f} F)
    if(VMDSM_PC_${F}_FOUND AND (VMDSM_MPI STREQUAL "auto" OR VMDSM_MPI STREQUAL f))
      list(APPEND VMDSM_MPI_FLAVOURS ${f})
    endif()
  endforeach()
  if(NOT VMDSM_MPI STREQUAL "auto" AND NOT VMDSM_MPI_FLAVOURS)
    message(FATAL_ERROR "VMDSM_MPI=${VMDSM_MPI} but pkg-config finds no "
      "${VMDSM_MPI} (Debian: libopenmpi-dev or libmpich-dev)")
  endif()
endif()
if(VMDSM_MPI_FLAVOURS)
  message(STATUS "vmdsm: MPI bootstrap with ${VMDSM_MPI_FLAVOURS} (first: the vmdsm program)")
else()
  message(STATUS "vmdsm: no MPI bootstrap (install libopenmpi-dev or libmpich-dev for one)")
endif()

# One program: main.cpp and version.cpp with vmdsm_app, and the bootstrap of `flavour`.
function(vmdsm_add_program name flavour)
  add_executable(${name} ${VMDSM_APP_MAIN})
  target_link_libraries(${name} PRIVATE vmdsm_app vmdsm_warnings)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
  if(flavour STREQUAL "none")
    target_sources(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/mpi_bootstrap_none.cpp)
  else()
    string(TOUPPER ${flavour} F)
    set(pretty "Open MPI")
    if(flavour STREQUAL "mpich")
      set(pretty "MPICH")
    endif()
    target_sources(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/mpi_bootstrap.cpp)
    target_link_libraries(${name} PRIVATE PkgConfig::VMDSM_PC_${F})
    target_compile_definitions(${name} PRIVATE "VMDSM_MPI_FLAVOUR=\"${pretty}\"")
  endif()
  add_dependencies(${name} vmdsm_version_header)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
endfunction()

# `vmdsm --version`: the version of project() and the git revision, in a header regenerated at
# every build (cmake/VersionHeader.cmake rewrites it only when it changes; the byproduct lets
# Ninja skip recompiling version.cpp when it did not).
set(VMDSM_VERSION_HEADER ${CMAKE_CURRENT_BINARY_DIR}/generated/app/version_info.h)
add_custom_target(vmdsm_version_header
  COMMAND ${CMAKE_COMMAND} -DOUT=${VMDSM_VERSION_HEADER} -DVERSION=${PROJECT_VERSION}
          -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -P ${PROJECT_SOURCE_DIR}/cmake/VersionHeader.cmake
  BYPRODUCTS ${VMDSM_VERSION_HEADER}
  VERBATIM)

if(VMDSM_MPI_FLAVOURS)
  list(GET VMDSM_MPI_FLAVOURS 0 VMDSM_MPI_MAIN)
  vmdsm_add_program(vmdsm ${VMDSM_MPI_MAIN})
  if(VMDSM_BUILD_TESTS)
    foreach(f IN LISTS VMDSM_MPI_FLAVOURS)
      if(NOT f STREQUAL VMDSM_MPI_MAIN)
        vmdsm_add_program(vmdsm-${f} ${f})
      endif()
    endforeach()
  endif()
else()
  vmdsm_add_program(vmdsm none)
endif()
set(VMDSM_MPI_FLAVOURS ${VMDSM_MPI_FLAVOURS} PARENT_SCOPE)
set(VMDSM_MPI_MAIN ${VMDSM_MPI_MAIN} PARENT_SCOPE)

# cmake --install: the program, its man pages and the bash completion (cmake/Install.cmake).
include(${PROJECT_SOURCE_DIR}/cmake/Install.cmake)
