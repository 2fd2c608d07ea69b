vloc_library(vloc_stage_verify SOURCES verify.cc DEPS vloc_localize vloc_io vloc_image)
vloc_stage(verify vloc_stage_verify main.cc)
