vloc_library(vloc_eval SOURCES retrieval_recall.cc DEPS vloc_geometry vloc_io)
vloc_test(vloc_eval_test SOURCES retrieval_recall_test.cc DEPS vloc_eval)
