vloc_library(vloc_matching SOURCES knn.cc mahalanobis.cc matcher.cc verify.cc
  DEPS vloc_camera vloc_features vloc_geometry vloc_io vloc_util Eigen3::Eigen flann::flann_cpp opencv_core opencv_calib3d)
target_include_directories(vloc_matching PUBLIC ${OpenCV_INCLUDE_DIRS})
vloc_test(vloc_matching_test SOURCES knn_test.cc mahalanobis_test.cc matching_test.cc DEPS vloc_matching)
