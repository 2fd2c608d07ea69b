# The stages as make rules over the artifacts of one run folder, $(RUN):
#
#   sift-mapping.h5, sift-query.h5     vloc-extract --feature sift   configs/extract-sift/
#   densevlad-model.h5                 vloc-train                    configs/train/
#   global-mapping.h5, global-query.h5 vloc-extract --feature densevlad  configs/extract-densevlad/
#   bow-model.h5                       vloc-train --type bow         configs/train-bow/
#   bow-mapping.h5, bow-query.h5       vloc-extract --feature bow    configs/extract-bow/
#   learned-mapping.h5, learned-query.h5  vloc-extract --feature learned (LEARNED_MODEL)
#                                      configs/extract-learned/
#   chunklet-mapping.h5                vloc-extract --feature chunklet-sift (for the presets of
#                                      LR_VS_PRESETS)  configs/extract-chunklet-sift/
#   <variant>/shortlist.txt            vloc-retrieve                 configs/retrieve/<variant>.toml
#                                      (variants bow*: on the BoW features, learned*: on the
#                                      learned descriptors, else DenseVLAD)
#   <variant>/rerank.{txt,nn.txt,sr.txt,details.jsonl,matches.h5}
#                                      vloc-rerank (per query: SHARDS)   configs/rerank/
#   report/                            vloc-evaluate over $(METHODS)     configs/evaluate/
#
# A rule removes its target before running the stage, so a changed preset or binary
# recomputes everything; the stages resume only from the .partial files an interrupted run
# left. A retrieval <variant> is named by its preset in configs/retrieve/ (densevlad, densevlad-gps,
# ...). Pipelines (pipelines/<name>.mk) add "LABEL=POSES" entries to METHODS.

# (Makefile.eval includes the pipelines before this file: prerequisites expand on reading.)
# METHODS without repeats, in first-seen order: pipelines that share a method (outdoor-sfm and
# outdoor-sfm-init both add SR-SfM-init) give one row.
uniq = $(if $1,$(firstword $1) $(call uniq,$(filter-out $(firstword $1),$1)))
EVAL_METHODS = $(strip $(call uniq,$(METHODS)))
method_files = $(foreach m,$(EVAL_METHODS),$(lastword $(subst =, ,$(m))))

# Extraction: with SHARDS > 1 each file is made as SHARDS shards over its images (make -j runs
# them in parallel; the "extract" array of scripts/slurm/submit.sh), then merged by vloc-merge.
#   extract_rules STEM, PREREQUISITES, EXTRACT-ARGUMENTS: $(RUN)/STEM-<part>.h5
define extract_rules
ifeq ($(SHARDS),1)
$(RUN)/$(1)-%.h5: $(2)
	rm -f $$@
	$(VLOC_EXTRACT) $(3) $$(DATASET_FLAGS) --part $$* -o $$@
else
$(foreach k,$(SHARD_IDS),
$(RUN)/$(1)-%.shard-$(k)-of-$(SHARDS).h5: $(2)
	rm -f $$@
	$(VLOC_EXTRACT) $(3) $$(DATASET_FLAGS) --part $$* -o $(RUN)/$(1)-$$*.h5 --shard $(k)/$(SHARDS)
)
$(RUN)/$(1)-%.h5: $(foreach k,$(SHARD_IDS),$(RUN)/$(1)-%.shard-$(k)-of-$(SHARDS).h5) $(VLOC_MERGE)
	$(VLOC_MERGE) -o $$@ --shards $(SHARDS)
endif
endef

$(eval $(call extract_rules,sift,$(DATASET_READY) $(VLOC_EXTRACT) $(call preset,extract-sift),\
  --config $(call preset,extract-sift) --feature sift))

$(RUN)/densevlad-model.h5: $(DATASET_READY) $(VLOC_TRAIN) $(call preset,train)
	rm -f $@
	$(VLOC_TRAIN) --config $(call preset,train) $(DATASET_FLAGS) -o $@

$(eval $(call extract_rules,global,$(RUN)/densevlad-model.h5 $(VLOC_EXTRACT) \
  $(call preset,extract-densevlad),--config $(call preset,extract-densevlad) --feature densevlad \
  --model $(RUN)/densevlad-model.h5))

$(RUN)/bow-model.h5: $(DATASET_READY) $(VLOC_TRAIN) $(call preset,train-bow)
	rm -f $@
	$(VLOC_TRAIN) --config $(call preset,train-bow) $(DATASET_FLAGS) -o $@

$(eval $(call extract_rules,bow,$(RUN)/bow-model.h5 $(VLOC_EXTRACT) $(call preset,extract-bow),\
  --config $(call preset,extract-bow) --feature bow --model $(RUN)/bow-model.h5))

# Learned global descriptors from the user's network (pipelines/outdoor-learned.mk).
$(eval $(call extract_rules,learned,$(LEARNED_MODEL) $(DATASET_READY) $(VLOC_EXTRACT) \
  $(call preset,extract-learned),--config $(call preset,extract-learned) --feature learned \
  --model $(LEARNED_MODEL)))

# Database features of affine-simulated views (thesis Sec. 2.3) for the local-reconstruction
# presets that retry with them (LR_VS_PRESETS below); the chunklets alone, without the
# descriptor variation of Mahalanobis matching.
$(eval $(call extract_rules,chunklet,$(DATASET_READY) $(VLOC_EXTRACT) \
  $(call preset,extract-chunklet-sift),--config $(call preset,extract-chunklet-sift) \
  --feature chunklet-sift --no-chunklet-variation))

# Variants with a configs/retrieve/bow*.toml preset retrieve on the BoW features (a static
# pattern rule: it takes precedence over the DenseVLAD pattern below).
BOW_VARIANTS := $(basename $(notdir $(wildcard configs/retrieve/bow*.toml)))
$(foreach v,$(BOW_VARIANTS),$(RUN)/$(v)/shortlist.txt): $(RUN)/%/shortlist.txt: \
    $(RUN)/bow-mapping.h5 $(RUN)/bow-query.h5 $(VLOC_RETRIEVE) configs/retrieve/%.toml
	rm -f $@
	$(VLOC_RETRIEVE) --config configs/retrieve/$*.toml --database $(RUN)/bow-mapping.h5 \
	  --queries $(RUN)/bow-query.h5 $(DATASET_FLAGS) -o $@

LEARNED_VARIANTS := $(basename $(notdir $(wildcard configs/retrieve/learned*.toml)))
$(foreach v,$(LEARNED_VARIANTS),$(RUN)/$(v)/shortlist.txt): $(RUN)/%/shortlist.txt: \
    $(RUN)/learned-mapping.h5 $(RUN)/learned-query.h5 $(VLOC_RETRIEVE) configs/retrieve/%.toml
	rm -f $@
	$(VLOC_RETRIEVE) --config configs/retrieve/$*.toml --database $(RUN)/learned-mapping.h5 \
	  --queries $(RUN)/learned-query.h5 $(DATASET_FLAGS) -o $@

$(RUN)/%/shortlist.txt: $(RUN)/global-mapping.h5 $(RUN)/global-query.h5 $(VLOC_RETRIEVE) \
    configs/retrieve/%.toml
	rm -f $@
	$(VLOC_RETRIEVE) --config configs/retrieve/$*.toml --database $(RUN)/global-mapping.h5 \
	  --queries $(RUN)/global-query.h5 $(DATASET_FLAGS) -o $@

RERANK_PRODUCTS := rerank.txt rerank.nn.txt rerank.sr.txt rerank.details.jsonl rerank.matches.h5
RERANK_INPUTS = $(RUN)/%/shortlist.txt $(RUN)/sift-mapping.h5 $(RUN)/sift-query.h5 \
  $(VLOC_RERANK) $(call preset,rerank)
rerank_command = $(VLOC_RERANK) --config $(call preset,rerank) $(DATASET_FLAGS) \
  --pairs $(RUN)/$(1)/shortlist.txt --query-features $(RUN)/sift-query.h5 \
  --database-features $(RUN)/sift-mapping.h5 -o $(RUN)/$(1)/rerank.txt

ifeq ($(SHARDS),1)
$(addprefix $(RUN)/%/,$(RERANK_PRODUCTS)): $(RERANK_INPUTS)
	rm -f $(addprefix $(RUN)/$*/,$(RERANK_PRODUCTS))
	$(call rerank_command,$*)
else
# One rule per shard K (make -j runs them in parallel), then one merge of every product.
define rerank_shard_rule
$(RUN)/%/rerank.shard-$(1)-of-$(SHARDS).txt: $(RERANK_INPUTS)
	rm -f $(RUN)/$$*/rerank*.shard-$(1)-of-$(SHARDS).*
	$$(call rerank_command,$$*) --shard $(1)/$(SHARDS)
endef
$(foreach k,$(SHARD_IDS),$(eval $(call rerank_shard_rule,$(k))))
$(addprefix $(RUN)/%/,$(RERANK_PRODUCTS)): \
    $(foreach k,$(SHARD_IDS),$(RUN)/%/rerank.shard-$(k)-of-$(SHARDS).txt) $(VLOC_MERGE)
	for f in $(RERANK_PRODUCTS); do $(VLOC_MERGE) -o $(RUN)/$*/$$f --shards $(SHARDS) || exit 1; done
endif

# Local reconstruction around each query (per query: SHARDS), one rule set per preset in
# configs/local-reconstruct/ (sfm, sfm-init, sfm-init-trans, sfm-init-colmap, sfm-forward,
# sfm-init-fallback, sfm-init-gps, sfm-init-gps-vs, 3d-direct, 3d-retrieval, 3d-retrieval-desc), then geo-registration with a
# preset of configs/geo-register/ (5dof, 7dof, colmap, 4dof, 4dof-gps):
#   <variant>/lr-<lr preset>.jsonl              local models
#   <variant>/lr-<lr preset>.<geo preset>.txt   poses (fallback: the SR pose)
# The 3D-structure-based baseline's presets (3d-direct, 3d-retrieval; pipelines/outdoor-3d.mk)
# localize against the global model of the database instead of reconstructing:
#   global-model.h5                    vloc-triangulate              configs/triangulate/
GLOBAL_MODEL_PRESETS := 3d-direct 3d-retrieval 3d-retrieval-desc
# Presets that retry a query registered by none of the SIFT features with the view-synthesis
# features (chunklet-mapping.h5, --view-synthesis-features).
LR_VS_PRESETS := sfm-init-gps-vs
LR_PRESETS := sfm sfm-init sfm-init-trans sfm-init-colmap sfm-forward sfm-init-fallback sfm-init-gps \
  $(LR_VS_PRESETS) $(GLOBAL_MODEL_PRESETS)
GEO_PRESETS := 5dof 7dof colmap 4dof 4dof-gps
uses_model = $(filter $(1),$(GLOBAL_MODEL_PRESETS))
uses_vs = $(filter $(1),$(LR_VS_PRESETS))
LR_INPUTS = $(RUN)/%/rerank.txt $(RUN)/sift-mapping.h5 $(RUN)/sift-query.h5 \
  $(VLOC_LOCAL_RECONSTRUCT) configs/local-reconstruct/$(1).toml \
  $(if $(call uses_model,$(1)),$(RUN)/global-model.h5) \
  $(if $(call uses_vs,$(1)),$(RUN)/chunklet-mapping.h5)
lr_command = $(VLOC_LOCAL_RECONSTRUCT) --config configs/local-reconstruct/$(2).toml \
  $(DATASET_FLAGS) --pairs $(RUN)/$(1)/rerank.txt --query-features $(RUN)/sift-query.h5 \
  --database-features $(RUN)/sift-mapping.h5 --matches $(RUN)/$(1)/rerank.matches.h5 \
  --anchor-poses $(RUN)/$(1)/rerank.sr.txt -o $(RUN)/$(1)/lr-$(2).jsonl \
  $(if $(call uses_model,$(2)),--model $(RUN)/global-model.h5) \
  $(if $(call uses_vs,$(2)),--view-synthesis-features $(RUN)/chunklet-mapping.h5)

# With SHARDS > 1, the model's tiles (configs/triangulate: tile-size-m) are split over the
# shards (a Slurm array: the "triangulate" step of scripts/slurm/submit.sh), then merged.
triangulate_command = $(VLOC_TRIANGULATE) --config $(call preset,triangulate) $(DATASET_FLAGS) \
  --features $(RUN)/sift-mapping.h5 -o $(RUN)/global-model.h5
ifeq ($(SHARDS),1)
$(RUN)/global-model.h5: $(RUN)/sift-mapping.h5 $(VLOC_TRIANGULATE) $(call preset,triangulate)
	rm -f $@
	$(triangulate_command)
else
define triangulate_shard_rule
$(RUN)/global-model.shard-$(1)-of-$(SHARDS).h5: $(RUN)/sift-mapping.h5 $(VLOC_TRIANGULATE) $(call preset,triangulate)
	rm -f $$@
	$$(triangulate_command) --shard $(1)/$(SHARDS)
endef
$(foreach k,$(SHARD_IDS),$(eval $(call triangulate_shard_rule,$(k))))
$(RUN)/global-model.h5: $(foreach k,$(SHARD_IDS),$(RUN)/global-model.shard-$(k)-of-$(SHARDS).h5) $(VLOC_MERGE)
	$(VLOC_MERGE) -o $@ --shards $(SHARDS)
endif
define lr_rules
ifeq ($(SHARDS),1)
$(RUN)/%/lr-$(1).jsonl: $(call LR_INPUTS,$(1))
	rm -f $$@
	$$(call lr_command,$$*,$(1))
else
$(foreach k,$(SHARD_IDS),
$(RUN)/%/lr-$(1).shard-$(k)-of-$(SHARDS).jsonl: $(call LR_INPUTS,$(1))
	rm -f $$@
	$$(call lr_command,$$*,$(1)) --shard $(k)/$(SHARDS)
)
$(RUN)/%/lr-$(1).jsonl: $(foreach k,$(SHARD_IDS),$(RUN)/%/lr-$(1).shard-$(k)-of-$(SHARDS).jsonl) $(VLOC_MERGE)
	$(VLOC_MERGE) -o $$@ --shards $(SHARDS)
endif
$(foreach g,$(GEO_PRESETS),
$(RUN)/%/lr-$(1).$(g).txt: $(RUN)/%/lr-$(1).jsonl $(RUN)/%/rerank.sr.txt $(VLOC_GEO_REGISTER) configs/geo-register/$(g).toml
	$(VLOC_GEO_REGISTER) --config configs/geo-register/$(g).toml $(DATASET_FLAGS) --models $$< --fallback-poses $(RUN)/$$*/rerank.sr.txt -o $$@
)
endef
$(foreach v,$(LR_PRESETS),$(eval $(call lr_rules,$(v))))

# The evaluated method list as a file that changes only when $(METHODS) does: a report made
# for other pipelines is redone (with .SECONDARY, missing method files alone would not force
# it while the old report is newer than every source).
.PHONY: FORCE
$(RUN)/report/methods.txt: FORCE
	@mkdir -p $(@D)
	@printf '%s\n' $(EVAL_METHODS) | cmp -s - $@ || printf '%s\n' $(EVAL_METHODS) >$@

# Pipelines may name the evaluation preset (the indoor ones: configs/evaluate/indoor.toml).
EVAL_PRESET ?= $(call preset,evaluate)
$(RUN)/report/evaluation.json: $(RUN)/report/methods.txt $(method_files) $(VLOC_EVALUATE) \
    $(EVAL_PRESET)
	$(VLOC_EVALUATE) --config $(EVAL_PRESET) $(DATASET_FLAGS) \
	  $(foreach m,$(EVAL_METHODS),--method $(m)) --run-dir $(RUN) \
	  $(foreach d,$(sort $(dir $(method_files))),--run-dir $(d)) -o $(RUN)/report \
	  --title "vloc on $(notdir $(DATASET)): $(PIPELINES)" >/dev/null

# Rerun one stage: remove its outputs (with partial and shard files), make them again. The
# stages after it are out of date from then on and rerun with the next make.
define rerun_stage
.PHONY: $(1)
$(1): $(VLOC_BINARIES)
	rm -rf $(2)
	$$(MAKE) -f Makefile.eval $(3)
endef
# (extract and train redo the BoW artifacts only where a pipeline uses them.)
BOW_USED = $(filter $(RUN)/bow%,$(method_files))
$(eval $(call rerun_stage,extract,$(RUN)/sift-*.h5* $(RUN)/global-*.h5* \
  $(if $(BOW_USED),$(RUN)/bow-mapping.h5* $(RUN)/bow-query.h5*),\
  $(RUN)/sift-mapping.h5 $(RUN)/sift-query.h5 $(RUN)/global-mapping.h5 $(RUN)/global-query.h5 \
  $(if $(BOW_USED),$(RUN)/bow-mapping.h5 $(RUN)/bow-query.h5)))
$(eval $(call rerun_stage,train,$(RUN)/densevlad-model.h5* \
  $(if $(BOW_USED),$(RUN)/bow-model.h5*),$(RUN)/densevlad-model.h5 \
  $(if $(BOW_USED),$(RUN)/bow-model.h5)))
$(eval $(call rerun_stage,retrieve,$(RUN)/*/shortlist.*,\
  $(sort $(foreach f,$(method_files),$(dir $(f))shortlist.txt))))
$(eval $(call rerun_stage,rerank,$(RUN)/*/rerank.*,\
  $(sort $(foreach f,$(method_files),$(dir $(f))rerank.txt))))
$(eval $(call rerun_stage,evaluate,$(RUN)/report,$(RUN)/report/evaluation.json))

# Cluster steps (scripts/slurm/submit.sh, docs/CLUSTER.md), in order:
#   slurm-shard-generate SHARD=K   a synthetic dataset's views K of SHARDS (vloc-synth --shard;
#                                  the task that completes the set publishes the dataset)
#   slurm-train                    the run's dataset record and the retrieval models
#   slurm-shard-extract SHARD=K    shard K of every feature file the pipelines read
#   slurm-merge-extract            the merged feature files
#   slurm-retrieve                 the shortlists
#   for each per-query stage S in SLURM_STAGES: `slurm-shard-S SHARD=K`, `slurm-merge-S`
#   slurm-evaluate                 the report (`benchmark` also prints the table)
# A step is done when `make -q` says its target is up to date: submit.sh skips those.
.PHONY: slurm-shard-generate slurm-train slurm-shard-extract slurm-merge-extract slurm-retrieve \
  slurm-shard-rerank slurm-merge-rerank slurm-shard-local-reconstruct \
  slurm-merge-local-reconstruct slurm-shard-triangulate slurm-merge-triangulate slurm-evaluate
RERANK_VARIANTS = $(sort $(foreach f,$(method_files),$(notdir $(patsubst %/,%,$(dir $(f))))))
# The feature files behind the variants' retrieval (bow*: BoW, learned*: learned, else
# DenseVLAD) and the models they need, besides the local features of every variant.
retrieval_stem = $(if $(filter bow%,$(1)),bow,$(if $(filter learned%,$(1)),learned,global))
RETRIEVAL_STEMS = $(sort $(foreach v,$(RERANK_VARIANTS),$(call retrieval_stem,$(v))))
EXTRACTED = $(foreach s,sift $(RETRIEVAL_STEMS),$(RUN)/$(s)-mapping.h5 $(RUN)/$(s)-query.h5) \
  $(if $(filter $(foreach p,$(LR_VS_PRESETS),%/lr-$(p).jsonl),$(LR_MODELS)),$(RUN)/chunklet-mapping.h5)
RETRIEVAL_MODELS = $(if $(filter global,$(RETRIEVAL_STEMS)),$(RUN)/densevlad-model.h5) \
  $(if $(filter bow,$(RETRIEVAL_STEMS)),$(RUN)/bow-model.h5)
# Local models behind the methods: <variant>/lr-<preset>.jsonl.
LR_MODELS = $(sort $(foreach f,$(method_files),$(if $(findstring /lr-,$(f)),\
  $(dir $(f))$(firstword $(subst ., ,$(notdir $(f)))).jsonl)))
# The global model (3d-* presets) is built before local-reconstruct, its tiles over the array.
GLOBAL_MODEL_USERS = $(filter $(foreach p,$(GLOBAL_MODEL_PRESETS),%/lr-$(p).jsonl),$(LR_MODELS))
SLURM_STAGES = rerank $(if $(GLOBAL_MODEL_USERS),triangulate) $(if $(LR_MODELS),local-reconstruct)
shard_of = $(if $(filter 1,$(SHARDS)),$(1),$(basename $(1)).shard-$(SHARD)-of-$(SHARDS)$(suffix $(1)))
# Generation in shards: only for a synthetic dataset's name (data/<scene>-<size>) not yet made.
GENERATED_NAME = $(notdir $(DATASET))
slurm-shard-generate: | $(VLOC_SYNTH)
	@if [ -f $(DATASET_RECORDS) ]; then echo "$(DATASET) exists"; else \
	  $(VLOC_SYNTH) --scene $(firstword $(subst -, ,$(GENERATED_NAME))) \
	    --size $(lastword $(subst -, ,$(GENERATED_NAME))) --seed $(SEED) --output $(DATASET) \
	    --shard $(SHARD)/$(SHARDS); fi
slurm-train: $(RUN)/dataset.json $(RETRIEVAL_MODELS)
slurm-shard-extract: $(foreach f,$(EXTRACTED),$(call shard_of,$(f)))
slurm-merge-extract: $(EXTRACTED)
slurm-retrieve: $(foreach v,$(RERANK_VARIANTS),$(RUN)/$(v)/shortlist.txt)
slurm-shard-rerank: $(foreach v,$(RERANK_VARIANTS),$(call shard_of,$(RUN)/$(v)/rerank.txt))
slurm-merge-rerank: $(foreach v,$(RERANK_VARIANTS),$(RUN)/$(v)/rerank.txt)
slurm-shard-local-reconstruct: $(foreach m,$(LR_MODELS),$(call shard_of,$(m)))
slurm-merge-local-reconstruct: $(LR_MODELS)
slurm-shard-triangulate: $(call shard_of,$(RUN)/global-model.h5)
slurm-merge-triangulate: $(RUN)/global-model.h5
slurm-evaluate: $(RUN)/report/evaluation.json

# `make -f Makefile.eval -s print-RUN` prints a variable (used by the cluster scripts).
print-%:
	@echo '$($*)'

# No artifact is "intermediate": make must never delete one after a run.
.SECONDARY:
