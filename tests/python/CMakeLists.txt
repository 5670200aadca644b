# The Python module's tests (pytest), one CTest test per file, run with the interpreter the module
# was built for and PYTHONPATH at the build tree's package (src/python/CMakeLists.txt), so
# scripts/test.sh runs them with everything else. Skipped as a whole when the module is off.
if(NOT TARGET _vmdsm)
  return()
endif()
# The tests need pytest, NumPy (and Pillow, through matplotlib, to read PNGs) in the module's
# interpreter; without pytest or NumPy they are not registered, and configuring says so.
execute_process(COMMAND ${VMDSM_PYTHON_EXECUTABLE} -c "import pytest, numpy"
  RESULT_VARIABLE vmdsm_pytest_rc OUTPUT_QUIET ERROR_QUIET)
if(NOT vmdsm_pytest_rc EQUAL 0)
  message(STATUS "Python module tests: off, ${VMDSM_PYTHON_EXECUTABLE} lacks pytest or NumPy "
                 "(apt-get install python3-pytest python3-numpy, or bash scripts/setup.sh)")
  return()
endif()
file(GLOB VMDSM_PYTHON_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.py)
foreach(t ${VMDSM_PYTHON_TESTS})
  get_filename_component(name ${t} NAME_WE)
  # -p no:cacheprovider and PYTHONDONTWRITEBYTECODE: nothing written into the source tree.
  add_test(NAME python.${name}
    COMMAND ${VMDSM_PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider ${t}
    WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(python.${name} PROPERTIES TIMEOUT 300
    ENVIRONMENT "PYTHONPATH=${VMDSM_PYTHON_BUILD_DIR};PYTHONDONTWRITEBYTECODE=1;VMDSM_TEST_PROGRAM=$<TARGET_FILE:vmdsm>")
endforeach()
