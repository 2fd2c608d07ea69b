# DensePV+S and DensePNV+S (thesis Sec. 4.4.2, Tab. 4.8): the query's pixels of people and
# transient objects (QUERY_LABELS: label maps and classes.json; vloc-synth labels chairs
# transient) are left out of the scores. Presets configs/verify/densepv-s.toml, densepnv-s.toml.
include pipelines/indoor.mk
METHODS += DensePV+S=$(RUN)/indoor-dense/verify-pv-s.txt \
  DensePNV+S=$(RUN)/indoor-dense/verify-pnv-s.txt
