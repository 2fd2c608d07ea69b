# Rules shared by the indoor pipelines (thesis ch. 4, InLoc) on an RGB-D database, included once
# by indoor-sparse.mk and indoor-dense.mk. DenseVLAD retrieval (top-100,
# configs/retrieve/densevlad.toml) feeds both; then, per pipeline <p> in {sparse, dense}:
#   indoor-<p>/rerank.*              vloc-rerank, homography re-ranking   configs/rerank/indoor-<p>.toml
#   indoor-<p>/lr-rgbd.jsonl         vloc-local-reconstruct --variant rgbd: pose candidates
#   indoor-<p>/lr-rgbd.poses.txt     the most-inliers poses (fallback: the SR pose)
#                                    configs/local-reconstruct/rgbd-<p>.toml
#   dense-mapping.h5, dense-query.h5 vloc-extract --feature dense-sift   configs/extract-dense/
# and vloc-evaluate uses InLoc's thresholds (configs/evaluate/indoor.toml).
ifndef VLOC_INDOOR_RULES
VLOC_INDOOR_RULES := 1
EVAL_PRESET := configs/evaluate/indoor.toml

$(RUN)/dense-%.h5: $(DATASET_READY) $(VLOC_EXTRACT) $(call preset,extract-dense)
	rm -f $@
	$(VLOC_EXTRACT) --config $(call preset,extract-dense) $(DATASET_FLAGS) --part $* \
	  --feature dense-sift -o $@

# indoor_rules(p, features): rerank and rgbd pose estimation of pipeline indoor-<p> on the
# <features>-{mapping,query}.h5 local features.
define indoor_rules
$(RUN)/indoor-$(1)/rerank.txt $(RUN)/indoor-$(1)/rerank.sr.txt $(RUN)/indoor-$(1)/rerank.nn.txt &: \
    $(RUN)/densevlad/shortlist.txt \
    $(RUN)/$(2)-mapping.h5 $(RUN)/$(2)-query.h5 $(VLOC_RERANK) configs/rerank/indoor-$(1).toml
	mkdir -p $(RUN)/indoor-$(1)
	rm -f $(RUN)/indoor-$(1)/rerank.*
	$(VLOC_RERANK) --config configs/rerank/indoor-$(1).toml $(DATASET_FLAGS) \
	  --pairs $(RUN)/densevlad/shortlist.txt --query-features $(RUN)/$(2)-query.h5 \
	  --database-features $(RUN)/$(2)-mapping.h5 -o $(RUN)/indoor-$(1)/rerank.txt
$(RUN)/indoor-$(1)/lr-rgbd.jsonl $(RUN)/indoor-$(1)/lr-rgbd.poses.txt &: \
    $(RUN)/indoor-$(1)/rerank.txt $(RUN)/indoor-$(1)/rerank.sr.txt $(VLOC_LOCAL_RECONSTRUCT) \
    configs/local-reconstruct/rgbd-$(1).toml
	rm -rf $(RUN)/indoor-$(1)/lr-rgbd.*
	$(VLOC_LOCAL_RECONSTRUCT) --config configs/local-reconstruct/rgbd-$(1).toml \
	  $(DATASET_FLAGS) --pairs $(RUN)/indoor-$(1)/rerank.txt \
	  --query-features $(RUN)/$(2)-query.h5 --database-features $(RUN)/$(2)-mapping.h5 \
	  --anchor-poses $(RUN)/indoor-$(1)/rerank.sr.txt -o $(RUN)/indoor-$(1)/lr-rgbd.jsonl \
	  --match-pictures $(RUN)/indoor-$(1)/lr-rgbd.matches
endef
# Pose verification of the DensePE candidates (pipelines/indoor-pv.mk):
#   indoor-dense/verify-pv.txt (+ .details.jsonl, .pictures/)   vloc-verify   configs/verify/
$(RUN)/indoor-dense/verify-pv.txt $(RUN)/indoor-dense/verify-pv.details.jsonl &: \
    $(RUN)/indoor-dense/lr-rgbd.jsonl $(VLOC_VERIFY) configs/verify/densepv.toml
	rm -rf $(RUN)/indoor-dense/verify-pv.*
	$(VLOC_VERIFY) --config configs/verify/densepv.toml $(DATASET_FLAGS) \
	  --candidates $(RUN)/indoor-dense/lr-rgbd.jsonl -o $(RUN)/indoor-dense/verify-pv.txt \
	  --pictures $(RUN)/indoor-dense/verify-pv.pictures
$(eval $(call indoor_rules,sparse,sift))
$(eval $(call indoor_rules,dense,dense))
endif
