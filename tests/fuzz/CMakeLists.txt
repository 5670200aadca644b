# libFuzzer harnesses (docs/reliability.md, "Fuzzing"), one .cpp each. With -DVMDSM_FUZZ=ON
# (clang) the top-level CMakeLists compiles every target with -fsanitize=fuzzer-no-link and each
# harness is linked with libFuzzer; `fuzzers` builds them all and run.sh runs them on copies of
# their seed corpora (corpus/<harness>/). Without it (GCC) each harness is linked with
# replay_main.cpp instead and ctest replays its corpus (fuzz_replay_<harness>), so the harnesses
# cannot rot and the inputs of crashes once found stay tested.
add_custom_target(fuzzers)

# vmdsm_add_fuzzer(NAME LIBS...): fuzz_NAME from NAME.cpp.
function(vmdsm_add_fuzzer name)
  add_executable(fuzz_${name} ${CMAKE_CURRENT_SOURCE_DIR}/${name}.cpp)
  target_include_directories(fuzz_${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(fuzz_${name} PRIVATE ${ARGN} vmdsm_warnings)
  if(VMDSM_FUZZ)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  else()
    target_sources(fuzz_${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/replay_main.cpp)
    add_test(NAME fuzz_replay_${name}
             COMMAND fuzz_${name} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  endif()
  add_dependencies(fuzzers fuzz_${name})
endfunction()

vmdsm_add_fuzzer(net_frame vmdsm_net)
vmdsm_add_fuzzer(net_hello vmdsm_net)
vmdsm_add_fuzzer(net_handshake vmdsm_net)
vmdsm_add_fuzzer(volume_header vmdsm_volume ZLIB::ZLIB)
foreach(format nrrd metaimage nifti mrc vtk tiff vti hdf5 dicom)
  vmdsm_add_fuzzer(import_${format} vmdsm_volume)
endforeach()
target_link_libraries(fuzz_import_hdf5 PRIVATE hdf5::hdf5)  # checks that no identifier stays open
vmdsm_add_fuzzer(scene_json vmdsm_render)
# Session files are read by src/cluster, which the libraries-only build leaves out; its reader
# needs only render, so the one file is compiled into the harness.
vmdsm_add_fuzzer(session_json vmdsm_render)
target_sources(fuzz_session_json PRIVATE ${PROJECT_SOURCE_DIR}/src/cluster/session.cpp)
# The viewer is left out of the libraries-only build too; the parsing the harnesses fuzz (the
# request reader and router, the token, the page protocol and the view state it decodes) is
# compiled into a small library of its own from the same sources.
find_package(Boost 1.74 REQUIRED)  # header-only: Beast and Asio
set(viewer_parsing access_token.cpp frame_source.cpp http_request.cpp protocol.cpp view_state.cpp)
list(TRANSFORM viewer_parsing PREPEND ${PROJECT_SOURCE_DIR}/src/viewer/)
add_library(vmdsm_fuzz_viewer STATIC ${viewer_parsing})
target_link_libraries(vmdsm_fuzz_viewer PUBLIC vmdsm_render Boost::headers PRIVATE vmdsm_warnings)
vmdsm_add_fuzzer(viewer_http vmdsm_fuzz_viewer)
vmdsm_add_fuzzer(viewer_ws vmdsm_fuzz_viewer)
