# Every dependency comes from a Debian 12 package installed by scripts/setup.sh.
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
# OpenImageIO's CMake config on Debian 12 points at /usr/include/opencv4 and at tool binaries
# that may be absent, so it is found through pkg-config instead (docs/design.md, "Build facts").
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)
pkg_check_modules(URING REQUIRED IMPORTED_TARGET liburing)
find_package(glm REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(ZLIB REQUIRED)
# Importers (src/volume/importers): libtiff for TIFF stacks, expat for VTK XML, the HDF5 C
# library (Debian's serial build: /usr/include/hdf5/serial, found by FindHDF5).
find_package(TIFF REQUIRED)
find_package(EXPAT REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
# DCMTK for DICOM series (libdcmtk-dev; its CMake config is clean on Debian 12).
find_package(DCMTK REQUIRED CONFIG)
# libcrypto's HMAC-SHA256 authenticates peers (src/net/auth.h).
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
if(VMDSM_BUILD_TESTS)
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()
