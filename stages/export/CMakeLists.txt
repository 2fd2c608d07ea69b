vloc_library(vloc_stage_export SOURCES export.cc DEPS vloc_io)
vloc_stage(export vloc_stage_export main.cc)
