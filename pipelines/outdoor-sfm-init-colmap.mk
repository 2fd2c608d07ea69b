# SR-SfM init. with COLMAP's image_registrator registering the query
# (configs/local-reconstruct/sfm-init-colmap.toml): the comparison row for vloc's P3P registrar
# (docs/OUTDOOR.md), e.g. PIPELINES="outdoor outdoor-sfm-init outdoor-sfm-init-colmap".
METHODS += SR-SfM-init-colmap=$(RUN)/densevlad/lr-sfm-init-colmap.5dof.txt
