vloc_library(vloc_eval SOURCES plot.cc pose_eval.cc retrieval_recall.cc
  DEPS vloc_geometry vloc_io opencv_core opencv_imgproc opencv_imgcodecs)
target_include_directories(vloc_eval PUBLIC ${OpenCV_INCLUDE_DIRS})
vloc_test(vloc_eval_test SOURCES pose_eval_test.cc retrieval_recall_test.cc DEPS vloc_eval)
