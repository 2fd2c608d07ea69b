# SparsePE (thesis Sec. 4.5.3, Tab. 4.3 "NetVLAD + SparsePE", here with DenseVLAD retrieval):
# RootSIFT mutual-NN matching re-ranked by homography inliers, P3P-LO-RANSAC against the depth
# of the top-10 database images; the pose with the most inliers.
#   NN-indoor  pose of the top retrieved database image (a lower bound)
include pipelines/indoor.mk
METHODS += NN-indoor=$(RUN)/indoor-sparse/rerank.nn.txt \
  SparsePE=$(RUN)/indoor-sparse/lr-rgbd.poses.txt
