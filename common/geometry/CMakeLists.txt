vloc_library(vloc_geometry SOURCES pose.cc similarity.cc absolute_pose.cc relative_pose.cc DEPS vloc_util Eigen3::Eigen Ceres::ceres opencv_calib3d)
vloc_test(vloc_geometry_test SOURCES pose_test.cc similarity_test.cc absolute_pose_test.cc relative_pose_test.cc DEPS vloc_geometry)
target_include_directories(vloc_geometry PUBLIC ${OpenCV_INCLUDE_DIRS})
