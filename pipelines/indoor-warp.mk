# DensePE refined by warping (vloc's, docs/INDOOR.md "Refinement by warping"): the DensePE
# candidates' poses refined with the database image warped into the query camera
# (configs/local-reconstruct/rgbd-dense-warp.toml), the most-inliers pose (DensePE-warp), and
# the same candidates verified by DensePV and DensePNV (DensePV-warp, DensePNV-warp). Use with
# indoor-dense (and indoor-pv, indoor-pnv) for the unrefined rows beside them.
include pipelines/indoor.mk
METHODS += DensePE-warp=$(RUN)/indoor-dense/lr-rgbd-warp.poses.txt
METHODS += DensePV-warp=$(RUN)/indoor-dense/verify-pv-warp.txt
METHODS += DensePNV-warp=$(RUN)/indoor-dense/verify-pnv-warp.txt
$(RUN)/indoor-dense/lr-rgbd-warp.jsonl $(RUN)/indoor-dense/lr-rgbd-warp.poses.txt &: \
    $(RUN)/indoor-dense/rerank.txt $(RUN)/indoor-dense/rerank.sr.txt $(VLOC_LOCAL_RECONSTRUCT) \
    configs/local-reconstruct/rgbd-dense-warp.toml
	rm -rf $(RUN)/indoor-dense/lr-rgbd-warp.*
	$(VLOC_LOCAL_RECONSTRUCT) --config configs/local-reconstruct/rgbd-dense-warp.toml \
	  $(DATASET_FLAGS) --pairs $(RUN)/indoor-dense/rerank.txt \
	  --query-features $(RUN)/dense-query.h5 --database-features $(RUN)/dense-mapping.h5 \
	  --anchor-poses $(RUN)/indoor-dense/rerank.sr.txt -o $(RUN)/indoor-dense/lr-rgbd-warp.jsonl
$(eval $(call verify_rule,pv-warp,densepv,,dense,lr-rgbd-warp))
$(eval $(call verify_rule,pnv-warp,densepnv,normals,dense,lr-rgbd-warp))
