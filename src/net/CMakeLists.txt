# vmdsm_net: the message layer (communicator, wire format, bootstrap, authentication, launcher).
file(GLOB VMDSM_NET_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(vmdsm_net ${VMDSM_NET_SOURCES})
target_include_directories(vmdsm_net PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(vmdsm_net
  PUBLIC vmdsm_base Threads::Threads
  PRIVATE PkgConfig::URING OpenSSL::Crypto vmdsm_warnings)
