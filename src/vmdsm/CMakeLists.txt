# vmdsm_vmdsm: the distributed shared memories (page DSM over userfaultfd, the paper's object DSM,
# the replicated store), ownership maps, brick sources and the voxel-access policies. DSM code
# only: its flags are in src/app/dsm_cli.h, its micro-benchmarks in bench/dsm.
file(GLOB VMDSM_DSM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(vmdsm_vmdsm ${VMDSM_DSM_SOURCES})
target_include_directories(vmdsm_vmdsm PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(vmdsm_vmdsm PUBLIC vmdsm_volume vmdsm_net Threads::Threads
  PRIVATE vmdsm_warnings)
