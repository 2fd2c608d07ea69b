# Pose verification with the scan graph (thesis Sec. 4.4.1, Fig. 4.7, Tab. 4.8 "w/ scan-graph"):
# a candidate renders the points of its own scan and of the scans linked to its database image
# (those seeing more than 10% of it, among the 10 nearest), so that fewer pixels of the
# synthetic view are empty. The graph is built once per dataset (scan-graph.json).
include pipelines/indoor.mk
METHODS += DensePV-graph=$(RUN)/indoor-dense/verify-pv-graph.txt \
  DensePNV-graph=$(RUN)/indoor-dense/verify-pnv-graph.txt \
  DensePV+S-graph=$(RUN)/indoor-dense/verify-pv-s-graph.txt
