vloc_library(vloc_camera SOURCES camera.cc equirectangular.cc DEPS vloc_util Eigen3::Eigen)
vloc_test(vloc_camera_test SOURCES camera_test.cc DEPS vloc_camera)
