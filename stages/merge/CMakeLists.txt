vloc_library(vloc_stage_merge SOURCES merge.cc DEPS vloc_io vloc_retrieval)
vloc_stage(merge vloc_stage_merge main.cc)
