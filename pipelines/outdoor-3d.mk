# The 3D-structure-based baseline beside the thesis's method (thesis Sec. 3.3.2, Tab. 3.2;
# docs/OUTDOOR.md, "The 3D-structure baseline"): the database triangulated once at its known
# poses (vloc-triangulate -> global-model.h5, configs/triangulate/), then per query
#   3D-direct          its descriptors matched to every point of the model (Lowe's ratio),
#                      P3P-LO-RANSAC (configs/local-reconstruct/3d-direct.toml)
#   3D-retrieval       hloc's localize_sfm: its verified matches with its top-20 re-ranked
#                      images lifted to the model's points (3d-retrieval.toml)
#   3D-retrieval-desc  its descriptors matched to the points seen by its top-20 re-ranked
#                      images (3d-retrieval-desc.toml)
#   SR-SfM-init        local reconstruction on the fly around the SR pose (outdoor-sfm-init.mk)
# Queries that are not registered keep their SR pose (recorded in the details).
METHODS += SR-SfM-init=$(RUN)/densevlad/lr-sfm-init.5dof.txt \
  3D-direct=$(RUN)/densevlad/lr-3d-direct.5dof.txt \
  3D-retrieval=$(RUN)/densevlad/lr-3d-retrieval.5dof.txt \
  3D-retrieval-desc=$(RUN)/densevlad/lr-3d-retrieval-desc.5dof.txt
