# Rules shared by the indoor pipelines (thesis ch. 4, InLoc) on an RGB-D database, included once
# by indoor-sparse.mk and indoor-dense.mk. DenseVLAD retrieval (top-200, of which the
# re-ranking verifies the top-100; configs/retrieve/densevlad.toml) feeds both; then, per pipeline <p> in {sparse, dense}:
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
# Pose verification of the DensePE candidates (thesis Sec. 4.3.4, 4.4), one variant V per
# preset configs/verify/<preset>.toml (pipelines/indoor-pv.mk, indoor-pnv.mk,
# indoor-semantic.mk, indoor-graph.mk):
#   indoor-<p>/verify-V.txt (+ .details.jsonl, dense: .pictures/)   vloc-verify
#   scan-graph.json                     vloc-verify --build-scan-graph (Sec. 4.4.1), once
# The query normal and label maps are read from QUERY_NORMALS and QUERY_LABELS (vloc-synth
# writes them for its building; docs/FORMATS.md, "Normal and label maps").
QUERY_NORMALS ?= $(DATASET)/query/normals
QUERY_LABELS ?= $(DATASET)/query/labels
$(RUN)/scan-graph.json: $(DATASET_READY) $(VLOC_VERIFY)
	$(VLOC_VERIFY) $(DATASET_FLAGS) --build-scan-graph $@
# verify_rule(V, preset, inputs[, p[, c]]): the candidates indoor-<p>/<c>.jsonl (default
# indoor-dense/lr-rgbd.jsonl) verified into indoor-<p>/verify-V.*; inputs among "normals labels
# graph". Pictures for the dense candidates only.
define verify_rule
$(RUN)/indoor-$(or $(4),dense)/verify-$(1).txt $(RUN)/indoor-$(or $(4),dense)/verify-$(1).details.jsonl &: \
    $(RUN)/indoor-$(or $(4),dense)/$(or $(5),lr-rgbd).jsonl $(VLOC_VERIFY) configs/verify/$(2).toml \
    $(if $(findstring graph,$(3)),$(RUN)/scan-graph.json)
	rm -rf $(RUN)/indoor-$(or $(4),dense)/verify-$(1).*
	$(VLOC_VERIFY) --config configs/verify/$(2).toml $(DATASET_FLAGS) \
	  --candidates $(RUN)/indoor-$(or $(4),dense)/$(or $(5),lr-rgbd).jsonl \
	  -o $(RUN)/indoor-$(or $(4),dense)/verify-$(1).txt \
	  $(if $(filter-out dense,$(or $(4),dense)),,--pictures $(RUN)/indoor-dense/verify-$(1).pictures) \
	  $(if $(findstring normals,$(3)),--query-normals $(QUERY_NORMALS)) \
	  $(if $(findstring labels,$(3)),--query-labels $(QUERY_LABELS)) \
	  $(if $(findstring graph,$(3)),--scan-graph $(RUN)/scan-graph.json)
endef
$(eval $(call verify_rule,pv,densepv,))
$(eval $(call verify_rule,pv-rel,densepv-rel,))
$(eval $(call verify_rule,nv,densenv,normals))
$(eval $(call verify_rule,pnv,densepnv,normals))
$(eval $(call verify_rule,pv-s,densepv-s,labels))
$(eval $(call verify_rule,pnv-s,densepnv-s,normals labels))
$(eval $(call verify_rule,pv-graph,densepv,graph))
$(eval $(call verify_rule,pnv-graph,densepnv,normals graph))
$(eval $(call verify_rule,pv-s-graph,densepv-s,labels graph))
$(eval $(call indoor_rules,sparse,sift))
$(eval $(call indoor_rules,dense,dense))
endif
