vloc_library(vloc_retrieval
  SOURCES densevlad.cc faiss_index.cc kmeans.cc pca.cc search.cc vlad.cc
  DEPS vloc_features vloc_io vloc_util Eigen3::Eigen faiss)
vloc_test(vloc_retrieval_test SOURCES retrieval_test.cc DEPS vloc_retrieval)
