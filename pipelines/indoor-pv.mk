# DensePV (thesis Sec. 4.3.4, Tab. 4.3 "InLoc"): the DensePE candidates re-ranked by pose
# verification with view synthesis (vloc-verify, configs/verify/densepv.toml). Use with
# indoor-dense for the DensePE row beside it: PIPELINES="indoor-sparse indoor-dense indoor-pv".
# The variants of Sec. 4.4 are indoor-pnv (normals), indoor-semantic (+S) and indoor-graph
# (the scan graph). DensePV-rel ranks the same renderings against each other
# (configs/verify/densepv-rel.toml, docs/INDOOR.md).
include pipelines/indoor.mk
METHODS += DensePV=$(RUN)/indoor-dense/verify-pv.txt
METHODS += DensePV-rel=$(RUN)/indoor-dense/verify-pv-rel.txt
