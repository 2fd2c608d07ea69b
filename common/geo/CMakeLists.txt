vloc_library(vloc_geo SOURCES utm.cc DEPS vloc_util Eigen3::Eigen ${GeographicLib_LIBRARIES})
target_include_directories(vloc_geo PRIVATE ${GeographicLib_INCLUDE_DIRS})
vloc_test(vloc_geo_test SOURCES utm_test.cc DEPS vloc_geo)
