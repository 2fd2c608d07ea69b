vloc_library(vloc_stage_triangulate SOURCES triangulate.cc DEPS vloc_colmap vloc_io vloc_localize)
vloc_stage(triangulate vloc_stage_triangulate main.cc)
