# app_tests: runs the built `vmdsm` program (VMDSM_BINARY) as a user would. One *_test.cpp per
# subcommand; globbed so engineers adding tests never edit this file.
file(GLOB VMDSM_APP_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
vmdsm_add_test(app_tests ${VMDSM_APP_TESTS})
# vmdsm_viewer: render_defaults_test checks the isovalue against the viewer's Otsu threshold.
target_link_libraries(app_tests PRIVATE vmdsm_volume vmdsm_viewer)
target_compile_definitions(app_tests PRIVATE VMDSM_BINARY="$<TARGET_FILE:vmdsm>"
  # install_test: `cmake --install` of this build into a temporary prefix.
  VMDSM_BUILD_DIR="${PROJECT_BINARY_DIR}" VMDSM_CMAKE="${CMAKE_COMMAND}"
  VMDSM_HAVE_HELP2MAN=$<BOOL:${VMDSM_HELP2MAN}>
  # install_test: the Python module is installed too when it is built (src/python).
  VMDSM_HAVE_PYTHON=$<TARGET_EXISTS:_vmdsm> VMDSM_PYTHON_INSTALL_DIR="${VMDSM_PYTHON_INSTALL_DIR}"
  VMDSM_PYTHON_EXECUTABLE="${VMDSM_PYTHON_EXECUTABLE}")
add_dependencies(app_tests vmdsm)
if(TARGET vmdsm_python)
  add_dependencies(app_tests vmdsm_python)
endif()
