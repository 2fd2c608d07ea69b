vloc_library(vloc_stage_convert SOURCES convert.cc DEPS vloc_io)
vloc_stage(convert vloc_stage_convert main.cc)
