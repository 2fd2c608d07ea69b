vloc_library(vloc_localize SOURCES dense_match.cc dense_network.cc global_model.cc local_sfm.cc pose_prior_ba.cc rgbd.cc rgbd_localize.cc view_synthesis.cc
  DEPS vloc_colmap vloc_geometry vloc_camera vloc_image vloc_io vloc_features vloc_matching vloc_retrieval vloc_util)
vloc_test(vloc_localize_test SOURCES dense_match_test.cc global_model_test.cc local_sfm_test.cc pose_prior_ba_test.cc rgbd_test.cc view_synthesis_test.cc DEPS vloc_localize)
