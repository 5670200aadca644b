# Every .cpp under src/volume (importers/ included) belongs to vmdsm_volume.
file(GLOB_RECURSE VMDSM_VOLUME_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(vmdsm_volume ${VMDSM_VOLUME_SOURCES})
target_include_directories(vmdsm_volume PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(vmdsm_volume
  PUBLIC vmdsm_base nlohmann_json::nlohmann_json Threads::Threads ZLIB::ZLIB
  PRIVATE vmdsm_warnings TIFF::TIFF EXPAT::EXPAT hdf5::hdf5
          DCMTK::dcmdata DCMTK::dcmjpeg DCMTK::dcmjpls DCMTK::ofstd DCMTK::oflog)
