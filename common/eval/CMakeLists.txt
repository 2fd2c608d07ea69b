# The report templates are compiled in (report.h); editing them reconfigures.
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/templates/report.html VLOC_REPORT_HTML)
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/templates/report.md VLOC_REPORT_MD)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
  templates/report.html templates/report.md)
configure_file(templates/report_templates.cc.in
  ${CMAKE_BINARY_DIR}/generated/common/eval/report_templates.cc @ONLY)
vloc_library(vloc_eval SOURCES plot.cc pose_eval.cc report.cc retrieval_recall.cc stage_costs.cc
  ${CMAKE_BINARY_DIR}/generated/common/eval/report_templates.cc
  DEPS vloc_geometry vloc_io opencv_core opencv_imgproc opencv_imgcodecs)
target_include_directories(vloc_eval PUBLIC ${OpenCV_INCLUDE_DIRS})
vloc_test(vloc_eval_test SOURCES pose_eval_test.cc report_test.cc retrieval_recall_test.cc
  DEPS vloc_eval)
