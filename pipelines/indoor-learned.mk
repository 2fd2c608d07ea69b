# DensePE with a learned dense descriptor (thesis Sec. 4.3.3, Tab. 4.3 "NetVLAD + DensePE": InLoc
# matches a network's feature maps coarse to fine): DENSE_NET names a network with two outputs,
# "coarse" and "fine" (scripts/train_dense_net.py trains one; bench/localize/indoor_learned.sh
# trains it on another building and runs this pipeline). Its coarse map is extracted for the
# re-ranking by homography (configs/rerank/indoor-dense.toml), both maps are matched coarse to
# fine for P3P-LO-RANSAC against the depth (configs/local-reconstruct/rgbd-dense.toml), and
# refined by warping (rgbd-dense-warp.toml; the warp rounds search dense RootSIFT):
#   densenet-mapping.h5, densenet-query.h5   vloc-extract --feature dense-net (the coarse map)
#   indoor-learned/rerank.*                   vloc-rerank
#   indoor-learned/lr-rgbd{,-warp}.jsonl      vloc-local-reconstruct --dense-model DENSE_NET
include pipelines/indoor.mk
ifeq ($(strip $(DENSE_NET)),)
$(error indoor-learned needs DENSE_NET=path/to/net.onnx (outputs "coarse" and "fine"; scripts/train_dense_net.py trains one))
endif
METHODS += DensePE-learned=$(RUN)/indoor-learned/lr-rgbd.poses.txt
METHODS += DensePE-learned-warp=$(RUN)/indoor-learned/lr-rgbd-warp.poses.txt
LEARNED_NET_FLAGS = --dense-model $(DENSE_NET) --dense-layers coarse,fine

$(RUN)/densenet-%.h5: $(DATASET_READY) $(VLOC_EXTRACT) $(DENSE_NET) $(call preset,extract-dense)
	rm -f $@
	$(VLOC_EXTRACT) --config $(call preset,extract-dense) $(DATASET_FLAGS) --part $* \
	  --feature dense-net --model $(DENSE_NET) \
	  --dense-layer coarse -o $@

$(RUN)/indoor-learned/rerank.txt $(RUN)/indoor-learned/rerank.sr.txt &: \
    $(RUN)/densevlad/shortlist.txt $(RUN)/densenet-mapping.h5 $(RUN)/densenet-query.h5 \
    $(VLOC_RERANK) configs/rerank/indoor-dense.toml
	mkdir -p $(RUN)/indoor-learned
	rm -f $(RUN)/indoor-learned/rerank.*
	$(VLOC_RERANK) --config configs/rerank/indoor-dense.toml $(DATASET_FLAGS) \
	  --pairs $(RUN)/densevlad/shortlist.txt --query-features $(RUN)/densenet-query.h5 \
	  --database-features $(RUN)/densenet-mapping.h5 -o $(RUN)/indoor-learned/rerank.txt

# learned_lr_rule(suffix, preset): the network's pose candidates under a local-reconstruct preset.
define learned_lr_rule
$(RUN)/indoor-learned/lr-rgbd$(1).jsonl $(RUN)/indoor-learned/lr-rgbd$(1).poses.txt &: \
    $(RUN)/indoor-learned/rerank.txt $(RUN)/indoor-learned/rerank.sr.txt $(DENSE_NET) \
    $(VLOC_LOCAL_RECONSTRUCT) configs/local-reconstruct/$(2).toml
	rm -rf $(RUN)/indoor-learned/lr-rgbd$(1).*
	$(VLOC_LOCAL_RECONSTRUCT) --config configs/local-reconstruct/$(2).toml $(DATASET_FLAGS) \
	  --pairs $(RUN)/indoor-learned/rerank.txt --query-features $(RUN)/densenet-query.h5 \
	  --database-features $(RUN)/densenet-mapping.h5 $(LEARNED_NET_FLAGS) \
	  --anchor-poses $(RUN)/indoor-learned/rerank.sr.txt -o $(RUN)/indoor-learned/lr-rgbd$(1).jsonl
endef
$(eval $(call learned_lr_rule,,rgbd-dense))
$(eval $(call learned_lr_rule,-warp,rgbd-dense-warp))
