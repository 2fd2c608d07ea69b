# The stages as make rules over the artifacts of one run folder, $(RUN):
#
#   sift-mapping.h5, sift-query.h5     vloc-extract --feature sift   configs/extract-sift/
#   densevlad-model.h5                 vloc-train                    configs/train/
#   global-mapping.h5, global-query.h5 vloc-extract --feature densevlad  configs/extract-densevlad/
#   <variant>/shortlist.txt            vloc-retrieve                 configs/retrieve/<variant>.toml
#   <variant>/rerank.{txt,nn.txt,sr.txt,details.jsonl,matches.h5}
#                                      vloc-rerank (per query: SHARDS)   configs/rerank/
#   report/                            vloc-evaluate over $(METHODS)     configs/evaluate/
#
# A retrieval <variant> is named by its preset in configs/retrieve/ (densevlad, densevlad-gps,
# ...). Pipelines (pipelines/<name>.mk) add "LABEL=POSES" entries to METHODS.

# (Makefile.eval includes the pipelines before this file: prerequisites expand on reading.)
method_files = $(foreach m,$(METHODS),$(lastword $(subst =, ,$(m))))

$(RUN)/sift-%.h5: $(DATASET_READY) $(VLOC_EXTRACT) $(call preset,extract-sift)
	$(VLOC_EXTRACT) --config $(call preset,extract-sift) --dataset $(DATASET) --part $* \
	  --feature sift -o $@

$(RUN)/densevlad-model.h5: $(DATASET_READY) $(VLOC_TRAIN) $(call preset,train)
	$(VLOC_TRAIN) --config $(call preset,train) --dataset $(DATASET) -o $@

$(RUN)/global-%.h5: $(RUN)/densevlad-model.h5 $(VLOC_EXTRACT) $(call preset,extract-densevlad)
	$(VLOC_EXTRACT) --config $(call preset,extract-densevlad) --dataset $(DATASET) --part $* \
	  --feature densevlad --model $< -o $@

$(RUN)/%/shortlist.txt: $(RUN)/global-mapping.h5 $(RUN)/global-query.h5 $(VLOC_RETRIEVE) \
    configs/retrieve/%.toml
	$(VLOC_RETRIEVE) --config configs/retrieve/$*.toml --database $(RUN)/global-mapping.h5 \
	  --queries $(RUN)/global-query.h5 --dataset $(DATASET) -o $@

RERANK_PRODUCTS := rerank.txt rerank.nn.txt rerank.sr.txt rerank.details.jsonl rerank.matches.h5
RERANK_INPUTS = $(RUN)/%/shortlist.txt $(RUN)/sift-mapping.h5 $(RUN)/sift-query.h5 \
  $(VLOC_RERANK) $(call preset,rerank)
rerank_command = $(VLOC_RERANK) --config $(call preset,rerank) --dataset $(DATASET) \
  --pairs $(RUN)/$(1)/shortlist.txt --query-features $(RUN)/sift-query.h5 \
  --database-features $(RUN)/sift-mapping.h5 -o $(RUN)/$(1)/rerank.txt

ifeq ($(SHARDS),1)
$(addprefix $(RUN)/%/,$(RERANK_PRODUCTS)): $(RERANK_INPUTS)
	$(call rerank_command,$*)
else
# One rule per shard K (make -j runs them in parallel), then one merge of every product.
define rerank_shard_rule
$(RUN)/%/rerank.shard-$(1)-of-$(SHARDS).txt: $(RERANK_INPUTS)
	$$(call rerank_command,$$*) --shard $(1)/$(SHARDS)
endef
$(foreach k,$(SHARD_IDS),$(eval $(call rerank_shard_rule,$(k))))
$(addprefix $(RUN)/%/,$(RERANK_PRODUCTS)): \
    $(foreach k,$(SHARD_IDS),$(RUN)/%/rerank.shard-$(k)-of-$(SHARDS).txt) $(VLOC_MERGE)
	for f in $(RERANK_PRODUCTS); do $(VLOC_MERGE) -o $(RUN)/$*/$$f --shards $(SHARDS) || exit 1; done
endif

$(RUN)/report/evaluation.json: $(method_files) $(VLOC_EVALUATE) $(call preset,evaluate)
	$(VLOC_EVALUATE) --config $(call preset,evaluate) --dataset $(DATASET) \
	  $(foreach m,$(METHODS),--method $(m)) --run-dir $(RUN) \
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
$(eval $(call rerun_stage,extract,$(RUN)/sift-*.h5* $(RUN)/global-*.h5*,\
  $(RUN)/sift-mapping.h5 $(RUN)/sift-query.h5 $(RUN)/global-mapping.h5 $(RUN)/global-query.h5))
$(eval $(call rerun_stage,train,$(RUN)/densevlad-model.h5*,$(RUN)/densevlad-model.h5))
$(eval $(call rerun_stage,retrieve,$(RUN)/*/shortlist.*,\
  $(sort $(foreach f,$(method_files),$(dir $(f))shortlist.txt))))
$(eval $(call rerun_stage,rerank,$(RUN)/*/rerank.*,\
  $(sort $(foreach f,$(method_files),$(dir $(f))rerank.txt))))
$(eval $(call rerun_stage,evaluate,$(RUN)/report,$(RUN)/report/evaluation.json))

# Cluster steps (scripts/slurm/submit.sh): everything before the per-query stages, then one
# shard of every per-query stage (SHARD=K), then `benchmark` merges and evaluates.
.PHONY: slurm-prepare slurm-shard
RERANK_VARIANTS = $(sort $(foreach f,$(method_files),$(notdir $(patsubst %/,%,$(dir $(f))))))
slurm-prepare: $(foreach v,$(RERANK_VARIANTS),$(RUN)/$(v)/shortlist.txt) \
    $(RUN)/sift-mapping.h5 $(RUN)/sift-query.h5
ifeq ($(SHARDS),1)
slurm-shard: $(foreach v,$(RERANK_VARIANTS),$(RUN)/$(v)/rerank.txt)
else
slurm-shard: $(foreach v,$(RERANK_VARIANTS),$(RUN)/$(v)/rerank.shard-$(SHARD)-of-$(SHARDS).txt)
	@test -n "$(SHARD)" || { echo "slurm-shard needs SHARD=K"; exit 2; }
endif

# `make -f Makefile.eval -s print-RUN` prints a variable (used by the cluster scripts).
print-%:
	@echo '$($*)'

# No artifact is "intermediate": make must never delete one after a run.
.SECONDARY:
