vloc_library(vloc_io
  SOURCES features_h5.cc format.cc h5_file.cc kapture.cc kapture_reconstruction.cc provenance.cc text_artifacts.cc
  DEPS vloc_camera vloc_geometry vloc_geo vloc_util HDF5::HDF5 nlohmann_json::nlohmann_json)
vloc_test(vloc_io_test
  SOURCES features_h5_test.cc kapture_test.cc provenance_test.cc text_artifacts_test.cc
  DEPS vloc_io)
