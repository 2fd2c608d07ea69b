vloc_library(vloc_features SOURCES dense.cc sift.cc
  DEPS vloc_io vloc_util opencv_core opencv_imgproc opencv_features2d)
target_include_directories(vloc_features PUBLIC ${OpenCV_INCLUDE_DIRS})
vloc_test(vloc_features_test SOURCES sift_test.cc DEPS vloc_features)
