vloc_library(vloc_stage_dataset_info SOURCES dataset_info.cc DEPS vloc_io vloc_image)
vloc_stage(dataset-info vloc_stage_dataset_info main.cc)
vloc_test(vloc_dataset_info_test SOURCES dataset_info_test.cc DEPS vloc_stage_dataset_info)
