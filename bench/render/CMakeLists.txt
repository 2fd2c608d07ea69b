# Optional: needs Mesa's OSMesa (libosmesa6-dev), not a dependency of vloc itself.
find_library(OSMESA_LIBRARY OSMesa)
if(OSMESA_LIBRARY)
  add_executable(bench_render_osmesa osmesa_compare.cc)
  target_link_libraries(bench_render_osmesa PRIVATE vloc_stage_synth ${OSMESA_LIBRARY})
endif()
