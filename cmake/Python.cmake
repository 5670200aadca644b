# The Python module (src/python, python/vmdsm): finds the interpreter and pybind11 and defines
#   VMDSM_PYTHON              AUTO (the default: build `import vmdsm` when both are found, decided
#                             again at every configure, so installing pybind11 later turns it on),
#                             ON (fail when they are missing) or OFF
#   VMDSM_PYTHON_ENABLED      the outcome
#   VMDSM_PYTHON_INSTALL_DIR  where cmake --install puts the package, relative to the prefix
#   VMDSM_PYTHON_EXECUTABLE   the interpreter the tests run (Python3_EXECUTABLE)
# Included by src/python/CMakeLists.txt only.
#
# Which interpreter: the one named by -DPython3_EXECUTABLE=..., else (scikit-build-core) the one
# running `pip install`, else Debian's /usr/bin/python3, the interpreter scripts/setup.sh installs
# NumPy and pytest for. A pyenv or virtualenv `python3` earlier on PATH usually has neither, and
# the module is built against one interpreter's headers and tested with that interpreter.
if(NOT DEFINED Python3_EXECUTABLE AND NOT SKBUILD AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The Python the module is built for")
endif()
find_package(Python3 3.9 COMPONENTS Interpreter Development.Module)
set(vmdsm_python_missing "")
if(NOT Python3_Development.Module_FOUND)
  set(vmdsm_python_missing "Python 3 headers (python3-dev)")
else()
  # pybind11's config reuses the Python3 found above (its FindPython mode).
  set(PYBIND11_FINDPYTHON ON)
  find_package(pybind11 2.6 CONFIG QUIET)
  if(NOT pybind11_FOUND)
    set(vmdsm_python_missing "pybind11 (pybind11-dev)")
  endif()
endif()
# A sanitizer build's module would need the sanitizer runtime preloaded into python3.
set(vmdsm_python_sanitized OFF)
if(CMAKE_CXX_FLAGS MATCHES "-fsanitize")
  set(vmdsm_python_sanitized ON)
endif()
set(VMDSM_PYTHON AUTO CACHE STRING
    "Build the Python module (import vmdsm; docs/python.md): AUTO (when found), ON or OFF")
set_property(CACHE VMDSM_PYTHON PROPERTY STRINGS AUTO ON OFF)
string(TOUPPER "${VMDSM_PYTHON}" vmdsm_python_choice)
if(vmdsm_python_choice STREQUAL "AUTO")
  if(vmdsm_python_missing STREQUAL "" AND NOT vmdsm_python_sanitized)
    set(VMDSM_PYTHON_ENABLED ON)
  else()
    set(VMDSM_PYTHON_ENABLED OFF)
  endif()
elseif(VMDSM_PYTHON)
  set(VMDSM_PYTHON_ENABLED ON)
  if(NOT vmdsm_python_missing STREQUAL "")
    message(FATAL_ERROR "VMDSM_PYTHON is ON but ${vmdsm_python_missing} was not found "
                        "(apt-get install pybind11-dev python3-dev, or bash scripts/setup.sh)")
  endif()
else()
  set(VMDSM_PYTHON_ENABLED OFF)
endif()
if(NOT VMDSM_PYTHON_ENABLED)
  if(NOT vmdsm_python_missing STREQUAL "")
    message(STATUS "Python module: off, ${vmdsm_python_missing} not found (apt-get install "
                   "pybind11-dev python3-dev python3-numpy python3-pytest, or bash "
                   "scripts/setup.sh; then reconfigure)")
  elseif(vmdsm_python_sanitized AND vmdsm_python_choice STREQUAL "AUTO")
    message(STATUS "Python module: off in a sanitizer build (-DVMDSM_PYTHON=ON to force)")
  else()
    message(STATUS "Python module: off (-DVMDSM_PYTHON=OFF)")
  endif()
  return()
endif()
set(VMDSM_PYTHON_EXECUTABLE ${Python3_EXECUTABLE} CACHE INTERNAL
    "The interpreter of the module and its tests")

# The package directory under the install prefix: scikit-build-core installs into the wheel's
# platlib root; otherwise the interpreter's own scheme for this prefix ("lib/python3.11/
# site-packages"; Debian's python3 looks in lib/python3/dist-packages under /usr and in
# lib/python3.X/dist-packages under /usr/local, which its 'posix_local' scheme names).
if(SKBUILD)
  set(vmdsm_python_default_dir ".")
else()
  execute_process(
    COMMAND ${Python3_EXECUTABLE} -c
      "import sys, sysconfig\n\
p = sys.argv[1]\n\
s = sysconfig.get_default_scheme() if hasattr(sysconfig, 'get_default_scheme') else 'posix_prefix'\n\
if s == 'posix_local' and p == '/usr': print('lib/python3/dist-packages')\n\
elif s == 'posix_local' and p == '/usr/local': print('lib/python%d.%d/dist-packages' % sys.version_info[:2])\n\
else: print('lib/python%d.%d/site-packages' % sys.version_info[:2])"
      ${CMAKE_INSTALL_PREFIX}
    OUTPUT_VARIABLE vmdsm_python_default_dir OUTPUT_STRIP_TRAILING_WHITESPACE
    RESULT_VARIABLE vmdsm_python_rc)
  if(NOT vmdsm_python_rc EQUAL 0 OR vmdsm_python_default_dir STREQUAL "")
    set(vmdsm_python_default_dir "lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/site-packages")
  endif()
endif()
set(VMDSM_PYTHON_INSTALL_DIR "${vmdsm_python_default_dir}" CACHE STRING
    "Where cmake --install puts the vmdsm package, relative to CMAKE_INSTALL_PREFIX")
message(STATUS "Python module: on (${Python3_EXECUTABLE} ${Python3_VERSION}, pybind11 "
               "${pybind11_VERSION}; installs into <prefix>/${VMDSM_PYTHON_INSTALL_DIR})")
