# vmdsm_vmdsm: the distributed shared memories (page DSM over userfaultfd, the paper's object DSM,
# the replicated store), ownership maps, brick sources and the voxel-access policies.
file(GLOB VMDSM_DSM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/*.c)
add_library(vmdsm_vmdsm ${VMDSM_DSM_SOURCES})
target_include_directories(vmdsm_vmdsm PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(vmdsm_vmdsm PUBLIC vmdsm_volume Threads::Threads
  PRIVATE vmdsm_warnings)
if(TARGET vmdsm_net)
  target_link_libraries(vmdsm_vmdsm PUBLIC vmdsm_net)
  target_compile_definitions(vmdsm_vmdsm PUBLIC VMDSM_HAVE_NET=1)
endif()
