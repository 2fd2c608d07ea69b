vloc_library(vloc_stage_evaluate SOURCES evaluate.cc DEPS vloc_eval vloc_image vloc_io)
vloc_stage(evaluate vloc_stage_evaluate main.cc)
