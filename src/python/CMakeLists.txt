# The Python module `import vmdsm` (docs/python.md): the extension _vmdsm (pybind11, the sources
# here) under the pure-Python package python/vmdsm/. Both are assembled in the build tree at
# ${PROJECT_BINARY_DIR}/python/vmdsm, which is what PYTHONPATH points at for the tests
# (tests/python) and what cmake --install copies (component "python").
include(${PROJECT_SOURCE_DIR}/cmake/Python.cmake)
if(NOT VMDSM_PYTHON_ENABLED)
  return()
endif()

set(VMDSM_PYTHON_BUILD_DIR ${PROJECT_BINARY_DIR}/python CACHE INTERNAL "")
set(vmdsm_package_dir ${VMDSM_PYTHON_BUILD_DIR}/vmdsm)

file(GLOB VMDSM_PYTHON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
# NO_EXTRAS: no -flto (a link-time optimised link of the whole renderer costs minutes on two
# cores and gains nothing measurable: the hot loops are in the libraries, compiled as usual).
pybind11_add_module(_vmdsm MODULE NO_EXTRAS ${VMDSM_PYTHON_SOURCES})
set_target_properties(_vmdsm PROPERTIES CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_include_directories(_vmdsm PRIVATE ${PROJECT_SOURCE_DIR}/src)
# vmdsm_app for the dataset check with its "run vmdsm brick first" hint (app/dataset_input.h),
# vmdsm_cluster for the renderer's compiled instances (cluster/render_instances.h), vmdsm_viewer
# for the Otsu isovalue `vmdsm render` defaults to.
target_link_libraries(_vmdsm PRIVATE vmdsm_app vmdsm_cluster vmdsm_viewer vmdsm_render
  vmdsm_volume PkgConfig::OIIO vmdsm_warnings)
target_compile_definitions(_vmdsm PRIVATE VMDSM_VERSION_STRING="${PROJECT_VERSION}")
set_target_properties(_vmdsm PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${vmdsm_package_dir})

# The package's .py files, copied next to the extension at build time.
file(GLOB VMDSM_PYTHON_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/python/vmdsm/*.py)
set(vmdsm_copied "")
foreach(f ${VMDSM_PYTHON_FILES})
  get_filename_component(name ${f} NAME)
  add_custom_command(OUTPUT ${vmdsm_package_dir}/${name}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${f} ${vmdsm_package_dir}/${name}
    DEPENDS ${f} VERBATIM)
  list(APPEND vmdsm_copied ${vmdsm_package_dir}/${name})
endforeach()
add_custom_target(vmdsm_python ALL DEPENDS ${vmdsm_copied} _vmdsm)

include(GNUInstallDirs)
install(TARGETS _vmdsm LIBRARY DESTINATION ${VMDSM_PYTHON_INSTALL_DIR}/vmdsm COMPONENT python)
install(FILES ${VMDSM_PYTHON_FILES} DESTINATION ${VMDSM_PYTHON_INSTALL_DIR}/vmdsm
  COMPONENT python)
# A wheel (pip install ., pyproject.toml) carries the vmdsm program too, as a script of the
# environment (its bin/), where vmdsm.program() looks for it; cmake --install has it in
# <prefix>/bin already (cmake/Install.cmake).
if(SKBUILD AND TARGET vmdsm)
  install(TARGETS vmdsm RUNTIME DESTINATION ${SKBUILD_SCRIPTS_DIR} COMPONENT python)
endif()
