# Street captures (docs/OUTDOOR.md, "Street captures"; vloc-synth --scene street): database
# photos taken walking forward a few metres apart, positions from a phone's GPS. Use with
# DATASET=data/street-small PIPELINES="outdoor outdoor-sfm-init outdoor-street":
#   SR-SfM-forward        the mapper retried with relaxed initial-pair and registration settings
#                         (configs/local-reconstruct/sfm-forward.toml), geo-registered by 4dof
#                         at 8 m (configs/geo-register/4dof-gps.toml)
#   SR-SfM-init-fallback  SR-SfM init. with the GPS-noisy database poses, from scratch where they
#                         register nothing (sfm-init-fallback.toml), 4dof at 8 m for those
#   SR-SfM-init-gps       SR-SfM init. that adjusts the GPS-noisy database poses with the points,
#                         each held at its geotag by a prior (sfm-init-gps.toml), the query
#                         matched to the points directly and guided by them where P3P's pose
#                         has too few inliers, the same fallback
#   SR-SfM-init-gps-vs    the same, and where no query registers, again against database
#                         features of affine-simulated views (thesis Sec. 2.3: chunklet-sift,
#                         sfm-init-gps-vs.toml): queries looking across the street at facades
#                         the database photos see at grazing angles
METHODS += SR-SfM-forward=$(RUN)/densevlad/lr-sfm-forward.4dof-gps.txt \
  SR-SfM-init-fallback=$(RUN)/densevlad/lr-sfm-init-fallback.4dof-gps.txt \
  SR-SfM-init-gps=$(RUN)/densevlad/lr-sfm-init-gps.4dof-gps.txt \
  SR-SfM-init-gps-vs=$(RUN)/densevlad/lr-sfm-init-gps-vs.4dof-gps.txt
