# Every bench/<name>.cpp is one program `<name>`, a plain driver with its own main(). Engineers
# add files; nobody needs to edit this. (bench/dsm is a library the `vmdsm` program links; the
# top-level CMakeLists.txt adds it.)
file(GLOB VMDSM_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(src ${VMDSM_BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE vmdsm_volume CLI11::CLI11 vmdsm_warnings)
  foreach(lib vmdsm_net vmdsm_vmdsm vmdsm_render vmdsm_cluster)
    if(TARGET ${lib})
      target_link_libraries(${name} PRIVATE ${lib})
    endif()
  endforeach()
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
endforeach()
# The inputs of bench/import_bench.sh are written by the formats' own libraries.
target_link_libraries(gen_import_inputs PRIVATE TIFF::TIFF hdf5::hdf5 DCMTK::dcmdata DCMTK::ofstd
  DCMTK::oflog)

# Renderer benchmarks (docs/accuracy.md, docs/performance.md): every
# bench/render/<name>.cpp is one program, linked to the renderer and the volume library only.
if(TARGET vmdsm_render)
  file(GLOB VMDSM_RENDER_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/render/*.cpp)
  foreach(src ${VMDSM_RENDER_BENCH_SOURCES})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE vmdsm_render vmdsm_volume CLI11::CLI11 vmdsm_warnings)
    target_compile_definitions(${name} PRIVATE
      VMDSM_DATASETS_DIR="${PROJECT_SOURCE_DIR}/../shared/datasets")
    set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
  endforeach()
endif()

# ---- net benchmarks (docs/net.md): every bench/net/<name>.cpp is one plain driver
# linked to the message layer only. Maintained by the net engineer. ----
if(TARGET vmdsm_net AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/net)
  file(GLOB VMDSM_NET_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/net/*.cpp)
  foreach(src ${VMDSM_NET_BENCH_SOURCES})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE vmdsm_net vmdsm_warnings)
    set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
  endforeach()
endif()
# ---- end of net benchmarks ----
