vloc_library(vloc_geometry SOURCES pose.cc similarity.cc DEPS vloc_util Eigen3::Eigen Ceres::ceres)
vloc_test(vloc_geometry_test SOURCES pose_test.cc similarity_test.cc DEPS vloc_geometry)
