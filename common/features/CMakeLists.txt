vloc_library(vloc_features SOURCES chunklets.cc dense.cc panorama.cc sift.cc
  DEPS vloc_camera vloc_io vloc_util opencv_core opencv_imgproc opencv_features2d)
target_include_directories(vloc_features PUBLIC ${OpenCV_INCLUDE_DIRS})
vloc_test(vloc_features_test SOURCES chunklets_test.cc panorama_test.cc sift_test.cc DEPS vloc_features)
