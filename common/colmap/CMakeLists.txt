vloc_library(vloc_colmap SOURCES colmap.cc
  DEPS vloc_camera vloc_geometry vloc_io vloc_util SQLite::SQLite3)
vloc_test(vloc_colmap_test SOURCES colmap_test.cc DEPS vloc_colmap)
