file(GLOB VMDSM_VOLUME_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
vmdsm_add_test(volume_tests ${VMDSM_VOLUME_TESTS})
# The format libraries write the test files of their importers.
target_link_libraries(volume_tests PRIVATE vmdsm_volume TIFF::TIFF hdf5::hdf5 DCMTK::dcmdata
  DCMTK::dcmjpeg DCMTK::dcmjpls DCMTK::ofstd DCMTK::oflog)
