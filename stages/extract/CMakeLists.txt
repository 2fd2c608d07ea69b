vloc_library(vloc_stage_extract SOURCES extract.cc DEPS vloc_retrieval vloc_features vloc_image vloc_io vloc_localize)
vloc_stage(extract vloc_stage_extract main.cc)
