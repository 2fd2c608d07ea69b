# DensePV (thesis Sec. 4.3.4, Tab. 4.3 "InLoc"): the DensePE candidates re-ranked by pose
# verification with view synthesis (vloc-verify, configs/verify/densepv.toml). Use with
# indoor-dense for the DensePE row beside it: PIPELINES="indoor-sparse indoor-dense indoor-pv".
# The variants of Sec. 4.4 are indoor-pnv (normals), indoor-semantic (+S) and indoor-graph
# (the scan graph). DensePV-rel ranks the same renderings against each other
# (configs/verify/densepv-rel.toml), DensePV-q75 scores them by the upper quartile of their
# cells (configs/verify/densepv-q75.toml; both vloc's, docs/INDOOR.md).
include pipelines/indoor.mk
METHODS += DensePV=$(RUN)/indoor-dense/verify-pv.txt
METHODS += DensePV-rel=$(RUN)/indoor-dense/verify-pv-rel.txt
# DensePV scored by the upper quartile of its cells instead of the median
# (configs/verify/densepv-q75.toml, docs/INDOOR.md).
METHODS += DensePV-q75=$(RUN)/indoor-dense/verify-pv-q75.txt
$(eval $(call verify_rule,pv-q75,densepv-q75,))
# The SparsePE candidates verified the same ways (SparsePE-PV, SparsePE-PV-rel).
METHODS += SparsePE-PV=$(RUN)/indoor-sparse/verify-pv.txt
METHODS += SparsePE-PV-rel=$(RUN)/indoor-sparse/verify-pv-rel.txt
$(eval $(call verify_rule,pv,densepv,,sparse))
$(eval $(call verify_rule,pv-rel,densepv-rel,,sparse))
# The same with the top-20 re-ranked images posed instead of the thesis's top-10 (more for the
# verification to choose from: docs/INDOOR.md): DensePE-20 is their most-inliers pose.
METHODS += DensePE-20=$(RUN)/indoor-dense/lr-rgbd-20.poses.txt
METHODS += DensePV-rel-20=$(RUN)/indoor-dense/verify-pv-rel-20.txt
$(RUN)/indoor-dense/lr-rgbd-20.jsonl $(RUN)/indoor-dense/lr-rgbd-20.poses.txt &: \
    $(RUN)/indoor-dense/rerank.txt $(RUN)/indoor-dense/rerank.sr.txt $(VLOC_LOCAL_RECONSTRUCT) \
    configs/local-reconstruct/rgbd-dense.toml
	rm -rf $(RUN)/indoor-dense/lr-rgbd-20.*
	$(VLOC_LOCAL_RECONSTRUCT) --config configs/local-reconstruct/rgbd-dense.toml \
	  $(DATASET_FLAGS) --pairs $(RUN)/indoor-dense/rerank.txt --pose-candidates 20 \
	  --query-features $(RUN)/dense-query.h5 --database-features $(RUN)/dense-mapping.h5 \
	  --anchor-poses $(RUN)/indoor-dense/rerank.sr.txt -o $(RUN)/indoor-dense/lr-rgbd-20.jsonl
$(RUN)/indoor-dense/verify-pv-rel-20.txt $(RUN)/indoor-dense/verify-pv-rel-20.details.jsonl &: \
    $(RUN)/indoor-dense/lr-rgbd-20.jsonl $(VLOC_VERIFY) configs/verify/densepv-rel.toml
	rm -rf $(RUN)/indoor-dense/verify-pv-rel-20.*
	$(VLOC_VERIFY) --config configs/verify/densepv-rel.toml $(DATASET_FLAGS) --max-candidates 20 \
	  --candidates $(RUN)/indoor-dense/lr-rgbd-20.jsonl \
	  -o $(RUN)/indoor-dense/verify-pv-rel-20.txt
