vloc_library(vloc_render
  SOURCES mesh.cc rasterizer.cc texture.cc
  DEPS vloc_camera vloc_geometry vloc_util opencv_core opencv_imgproc)
target_include_directories(vloc_render PUBLIC ${OpenCV_INCLUDE_DIRS})
vloc_test(vloc_render_test SOURCES rasterizer_test.cc texture_test.cc DEPS vloc_render)
