# DensePV (thesis Sec. 4.3.4, Tab. 4.3 "InLoc"): the DensePE candidates re-ranked by pose
# verification with view synthesis (vloc-verify). Use with indoor-dense for the DensePE row
# beside it: PIPELINES="indoor-sparse indoor-dense indoor-pv". Not built yet: the scan graph,
# normals (DensePNV) and semantics of Sec. 4.4.
include pipelines/indoor.mk
METHODS += DensePV=$(RUN)/indoor-dense/verify-pv.txt
