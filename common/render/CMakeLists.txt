vloc_library(vloc_render
  SOURCES mesh.cc photometric.cc rasterizer.cc raycaster.cc texture.cc
  DEPS vloc_camera vloc_geometry vloc_util opencv_core opencv_imgproc)
target_include_directories(vloc_render PUBLIC ${OpenCV_INCLUDE_DIRS})
vloc_test(vloc_render_test SOURCES photometric_test.cc raycaster_test.cc rasterizer_test.cc texture_test.cc DEPS vloc_render)
