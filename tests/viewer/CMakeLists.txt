# viewer_tests: protocol validation, access tokens, the render loop and the server over loopback.
file(GLOB VMDSM_VIEWER_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
vmdsm_add_test(viewer_tests ${VMDSM_VIEWER_TESTS})
target_link_libraries(viewer_tests PRIVATE vmdsm_viewer)
find_package(Boost 1.74 REQUIRED)
target_link_libraries(viewer_tests PRIVATE Boost::headers)  # Beast client in the server test

# A small generated dataset for the tests (no importer or shared data needed).
add_executable(viewer_test_volume make_test_volume.cpp)
target_link_libraries(viewer_test_volume PRIVATE vmdsm_volume vmdsm_warnings)
add_dependencies(viewer_tests viewer_test_volume)
target_compile_definitions(viewer_tests PRIVATE
  VIEWER_TEST_VOLUME_TOOL="$<TARGET_FILE:viewer_test_volume>")

# The real-browser test: headless Chromium driven by playwright-core (tests/viewer/browser).
# Skips (exit 77) with the reason when chromium, node or npm is missing.
add_test(NAME viewer_browser
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/browser/run.sh
          $<TARGET_FILE:vmdsm> $<TARGET_FILE:viewer_test_volume> ${CMAKE_CURRENT_BINARY_DIR}/browser)
set_tests_properties(viewer_browser PROPERTIES LABELS browser SKIP_RETURN_CODE 77 TIMEOUT 300
  RESOURCE_LOCK viewer_browser_workdir RUN_SERIAL ON)
# The same page over a cluster: `vmdsm view --nodes 3 --dsm page` (supervisor + two workers).
add_test(NAME viewer_browser_cluster
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/browser/run.sh
          $<TARGET_FILE:vmdsm> $<TARGET_FILE:viewer_test_volume> ${CMAKE_CURRENT_BINARY_DIR}/browser)
set_tests_properties(viewer_browser_cluster PROPERTIES LABELS browser SKIP_RETURN_CODE 77 TIMEOUT 300
  RESOURCE_LOCK viewer_browser_workdir RUN_SERIAL ON ENVIRONMENT "VMDSM_VIEWER_ARGS=--nodes 3 --dsm page;VMDSM_VIEWER_NODE=rank 1")

# cluster_source_test.cpp starts worker processes of the real program (`vmdsm view --rank r …`).
if(TARGET vmdsm)
  add_dependencies(viewer_tests vmdsm)
  target_compile_definitions(viewer_tests PRIVATE VMDSM_PROGRAM="$<TARGET_FILE:vmdsm>")
endif()
