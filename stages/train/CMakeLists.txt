vloc_library(vloc_stage_train SOURCES train.cc DEPS vloc_stage_extract vloc_retrieval vloc_matching)
vloc_stage(train vloc_stage_train main.cc)
