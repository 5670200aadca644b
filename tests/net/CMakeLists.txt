# net_tests: wire format, decoder (randomized), bootstrap, handshake, in-process clusters, and
# multi-process runs of `vmdsm net-test` under `vmdsm launch`, mpirun, srun-like environments
# and host files (those spawn the vmdsm binary named by VMDSM_BINARY).
file(GLOB VMDSM_NET_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
vmdsm_add_test(net_tests ${VMDSM_NET_TESTS})
target_link_libraries(net_tests PRIVATE vmdsm_net)
if(TARGET vmdsm)
  add_dependencies(net_tests vmdsm)
  target_compile_definitions(net_tests PRIVATE VMDSM_BINARY="$<TARGET_FILE:vmdsm>")
endif()

