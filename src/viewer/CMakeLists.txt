# vmdsm_viewer: the HTTP/WebSocket server, protocol and page of `vmdsm view` (docs/viewer.md).
find_package(Boost 1.74 REQUIRED)   # header-only: Beast and Asio
find_package(JPEG REQUIRED)          # libjpeg-turbo

file(GLOB VMDSM_VIEWER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
file(GLOB VMDSM_VIEWER_PAGE CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/page/*)
list(SORT VMDSM_VIEWER_PAGE)

# The page is embedded into the binary, so the viewer needs no files at run time.
set(VMDSM_VIEWER_ASSETS_CPP ${CMAKE_CURRENT_BINARY_DIR}/page_assets.cpp)
add_custom_command(
  OUTPUT ${VMDSM_VIEWER_ASSETS_CPP}
  COMMAND ${CMAKE_COMMAND} -DOUT=${VMDSM_VIEWER_ASSETS_CPP} "-DINPUTS=${VMDSM_VIEWER_PAGE}"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
  DEPENDS ${VMDSM_VIEWER_PAGE} ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
  COMMENT "Embedding the viewer page"
  VERBATIM)

add_library(vmdsm_viewer ${VMDSM_VIEWER_SOURCES} ${VMDSM_VIEWER_ASSETS_CPP})
target_include_directories(vmdsm_viewer PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(vmdsm_viewer
  PUBLIC vmdsm_volume vmdsm_render vmdsm_cluster nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE Boost::headers JPEG::JPEG PkgConfig::OIIO vmdsm_warnings)
