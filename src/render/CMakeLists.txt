# vmdsm_render: camera, traversal, intersection, shading, tile renderer, framebuffer, image output.
# Every .cpp under src/render belongs to it; the templates (traversal, TileRenderer) are headers.
file(GLOB_RECURSE VMDSM_RENDER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(vmdsm_render ${VMDSM_RENDER_SOURCES})
target_include_directories(vmdsm_render PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(vmdsm_render
  PUBLIC vmdsm_volume glm::glm nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE PkgConfig::OIIO vmdsm_warnings)
# The packet kernels must round like the scalar traversal (no fused multiply-add): packet.h.
set_source_files_properties(packet.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
