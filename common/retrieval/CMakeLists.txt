vloc_library(vloc_retrieval
  SOURCES bow.cc densevlad.cc faiss_index.cc kmeans.cc learned.cc pca.cc search.cc vlad.cc
  DEPS vloc_features vloc_io vloc_util Eigen3::Eigen faiss opencv_dnn)
vloc_test(vloc_retrieval_test SOURCES retrieval_test.cc bow_test.cc DEPS vloc_retrieval)
vloc_test(vloc_learned_test SOURCES learned_test.cc DEPS vloc_retrieval)
