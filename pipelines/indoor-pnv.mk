# DenseNV and DensePNV (thesis Sec. 4.4.1, Eqs. 4.5-4.8, Tab. 4.8): pose verification by the
# agreement of surface normals — the database's from its depth (a plane fit in 5x5 pixels),
# rendered at the candidate pose, against the query's normal map (QUERY_NORMALS: vloc-synth's
# exact maps, or a network's) — alone (DenseNV) or as a weight of DensePV's descriptor
# similarity (DensePNV). Presets configs/verify/densenv.toml, densepnv.toml.
include pipelines/indoor.mk
METHODS += DenseNV=$(RUN)/indoor-dense/verify-nv.txt DensePNV=$(RUN)/indoor-dense/verify-pnv.txt
# DensePNV scored by the upper quartile of its cells (vloc's: configs/verify/densepnv-q75.toml).
METHODS += DensePNV-q75=$(RUN)/indoor-dense/verify-pnv-q75.txt
$(eval $(call verify_rule,pnv-q75,densepnv-q75,normals))
# The SparsePE candidates verified by DensePNV (beside indoor-pv's SparsePE-PV; docs/INDOOR.md).
METHODS += SparsePE-PNV=$(RUN)/indoor-sparse/verify-pnv.txt
$(eval $(call verify_rule,pnv,densepnv,normals,sparse))
