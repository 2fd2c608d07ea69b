vloc_library(vloc_image SOURCES image_io.cc DEPS vloc_util opencv_core OpenImageIO::OpenImageIO)
target_include_directories(vloc_image PUBLIC ${OpenCV_INCLUDE_DIRS})
vloc_test(vloc_image_test SOURCES image_io_test.cc DEPS vloc_image)
vloc_test(vloc_image_threads_test SOURCES image_io_threads_test.cc DEPS vloc_image)
