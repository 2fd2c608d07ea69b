add_subdirectory(dataset_info)
add_subdirectory(synth)
