file(GLOB VMDSM_DSM_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
vmdsm_add_test(vmdsm_tests ${VMDSM_DSM_TESTS})
# vmdsm_dsm_cli: the tests parse DSM flags as the program does (src/app/dsm_cli.h).
target_link_libraries(vmdsm_tests PRIVATE vmdsm_vmdsm vmdsm_dsm_cli)
