vloc_library(vloc_stage_local_reconstruct SOURCES local_reconstruct.cc global_variant.cc rgbd_variant.cc
  DEPS vloc_colmap vloc_matching vloc_io vloc_localize)
vloc_stage(local-reconstruct vloc_stage_local_reconstruct main.cc)
