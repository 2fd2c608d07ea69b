vloc_library(vloc_stage_retrieve SOURCES retrieve.cc DEPS vloc_retrieval vloc_io)
vloc_stage(retrieve vloc_stage_retrieve main.cc)
