# The thesis's best outdoor method alone (Tab. 3.2): SR-SfM init. — database images fixed at
# their known poses around the SR pose, the query registered by vloc's P3P-LO-RANSAC against
# the points COLMAP triangulated; SR fallback. Use it instead of outdoor-sfm for a quick run
# (e.g. PIPELINES="outdoor outdoor-sfm-init").
METHODS += SR-SfM-init=$(RUN)/densevlad/lr-sfm-init.5dof.txt
