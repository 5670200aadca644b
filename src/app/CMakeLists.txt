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
list(REMOVE_ITEM VMDSM_APP_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/dsm_cli.cpp ${VMDSM_APP_MAIN})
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

add_executable(vmdsm ${VMDSM_APP_MAIN})
target_link_libraries(vmdsm PRIVATE vmdsm_app vmdsm_warnings)
set_target_properties(vmdsm PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

# `vmdsm --version`: the version of project() and the git revision, in a header regenerated at
# every build (cmake/VersionHeader.cmake rewrites it only when it changes; the byproduct lets
# Ninja skip recompiling version.cpp when it did not).
set(VMDSM_VERSION_HEADER ${CMAKE_CURRENT_BINARY_DIR}/generated/app/version_info.h)
add_custom_target(vmdsm_version_header
  COMMAND ${CMAKE_COMMAND} -DOUT=${VMDSM_VERSION_HEADER} -DVERSION=${PROJECT_VERSION}
          -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -P ${PROJECT_SOURCE_DIR}/cmake/VersionHeader.cmake
  BYPRODUCTS ${VMDSM_VERSION_HEADER}
  VERBATIM)
add_dependencies(vmdsm vmdsm_version_header)
target_include_directories(vmdsm PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)

# cmake --install: the program, its man pages and the bash completion (cmake/Install.cmake).
include(${PROJECT_SOURCE_DIR}/cmake/Install.cmake)
