file(GLOB VMDSM_BASE_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
vmdsm_add_test(base_tests ${VMDSM_BASE_TESTS})
target_link_libraries(base_tests PRIVATE vmdsm_base)
