# vmdsm_base: what every folder uses (Result/Status, formatting, fd I/O, parallelFor, thread
# annotations, the checked JSON reader). It depends on no other folder.
file(GLOB VMDSM_BASE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(vmdsm_base ${VMDSM_BASE_SOURCES})
target_include_directories(vmdsm_base PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(vmdsm_base
  PUBLIC nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE vmdsm_warnings)
