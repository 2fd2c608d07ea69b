vloc_library(vloc_stage_rerank SOURCES rerank.cc DEPS vloc_matching vloc_io)
vloc_stage(rerank vloc_stage_rerank main.cc)
