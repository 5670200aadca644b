# vmdsm_bench_dsm: the DSM micro-benchmarks beside their bare C baselines (dsm_bench.h,
# bare_fault.h). A library, not a program: its one front end is the `vmdsm bench-dsm`
# subcommand (src/app/cmd_bench_dsm.cpp), so the top-level CMakeLists.txt adds this folder
# even when VMDSM_BUILD_BENCH is off.
add_library(vmdsm_bench_dsm ${CMAKE_CURRENT_SOURCE_DIR}/dsm_bench.cpp
                            ${CMAKE_CURRENT_SOURCE_DIR}/bare_fault.c)
# Its headers are included from the source tree's root ("bench/dsm/dsm_bench.h"), so no bench/
# folder name can shadow a src/ folder in the program's includes.
target_include_directories(vmdsm_bench_dsm PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(vmdsm_bench_dsm PUBLIC vmdsm_vmdsm vmdsm_net nlohmann_json::nlohmann_json
  Threads::Threads PRIVATE vmdsm_warnings)
