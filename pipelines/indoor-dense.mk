# DensePE (thesis Sec. 4.3.3, Tab. 4.3 "NetVLAD + DensePE", here with DenseVLAD retrieval and
# dense RootSIFT instead of VGG16 features): coarse dense matching re-ranked by homography
# inliers, coarse-to-fine matching and P3P-LO-RANSAC against the depth of the top-10 database
# images; the pose with the most inliers.
include pipelines/indoor.mk
METHODS += DensePE=$(RUN)/indoor-dense/lr-rgbd.poses.txt
