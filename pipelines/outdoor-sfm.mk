# Local 3D reconstruction on the fly (thesis Sec. 3.4.2, Tab. 3.2) from the SR pose's
# neighbourhood (database images within 25 m among the top-200 re-ranked):
#   SR-SfM               COLMAP mapper from scratch, geo-registered with the 5DoF similarity
#   SR-SfM-7dof          the same local models, naive 7DoF geo-registration
#   SR-SfM-colmap-align  the same local models, COLMAP's model_aligner (peer baseline)
#   SR-SfM-4dof          the same local models, the rotation from the database orientations
#                        (scale and translation from the geotags: robust to geotag noise)
#   SR-SfM-init          database images fixed at their known poses (triangulate, register)
#   SR-SfM-init+trans    as SR-SfM-init with transitive matching
# A query COLMAP cannot register falls back to its SR pose (recorded in the details).
METHODS += SR-SfM=$(RUN)/densevlad/lr-sfm.5dof.txt \
  SR-SfM-7dof=$(RUN)/densevlad/lr-sfm.7dof.txt \
  SR-SfM-colmap-align=$(RUN)/densevlad/lr-sfm.colmap.txt \
  SR-SfM-4dof=$(RUN)/densevlad/lr-sfm.4dof.txt \
  SR-SfM-init=$(RUN)/densevlad/lr-sfm-init.5dof.txt \
  SR-SfM-init+trans=$(RUN)/densevlad/lr-sfm-init-trans.5dof.txt
