vloc_library(vloc_geometry SOURCES pose.cc DEPS vloc_util Eigen3::Eigen)
vloc_test(vloc_geometry_test SOURCES pose_test.cc DEPS vloc_geometry)
