# Shared variables and rules of every pipeline (included by Makefile.eval).
# Stage binaries live in $(BUILD)/stages/<stage>/vloc-<stage>. A binary is a prerequisite of
# the artifacts it makes; its own rule only makes sure the build ran, so a rebuilt binary
# reruns its stage and everything after it.

stage_bin = $(BUILD)/stages/$(1)/vloc-$(subst _,-,$(1))
VLOC_DATASET_INFO := $(call stage_bin,dataset_info)
VLOC_SYNTH := $(call stage_bin,synth)
VLOC_EXTRACT := $(call stage_bin,extract)
VLOC_TRAIN := $(call stage_bin,train)
VLOC_RETRIEVE := $(call stage_bin,retrieve)
VLOC_RERANK := $(call stage_bin,rerank)
VLOC_MERGE := $(call stage_bin,merge)
VLOC_EVALUATE := $(call stage_bin,evaluate)
VLOC_LOCAL_RECONSTRUCT := $(call stage_bin,local_reconstruct)
VLOC_GEO_REGISTER := $(call stage_bin,geo_register)
VLOC_VERIFY := $(call stage_bin,verify)
VLOC_TRIANGULATE := $(call stage_bin,triangulate)
VLOC_BINARIES := $(VLOC_DATASET_INFO) $(VLOC_SYNTH) $(VLOC_EXTRACT) $(VLOC_TRAIN) \
  $(VLOC_RETRIEVE) $(VLOC_RERANK) $(VLOC_MERGE) $(VLOC_EVALUATE) $(VLOC_LOCAL_RECONSTRUCT) \
  $(VLOC_GEO_REGISTER) $(VLOC_VERIFY) $(VLOC_TRIANGULATE)
$(VLOC_BINARIES): | build ;

# Methods compared by vloc-evaluate: "LABEL=POSES", added by each pipelines/<name>.mk.
METHODS :=

# The preset of a stage: configs/<stage>/$(CONFIG).toml.
preset = configs/$(1)/$(CONFIG).toml

# A dataset summary with its provenance sidecar. DATASET must name a kapture dataset.
$(OUT)/info.json: $(VLOC_DATASET_INFO)
	@test -n "$(DATASET)" || { echo "set DATASET=path/to/kapture"; exit 2; }
	$(VLOC_DATASET_INFO) --config configs/dataset-info/default.toml $(DATASET_PART_FLAGS) --json $@

# Synthetic datasets: data/<scene>-<size>, e.g. data/city-small, data/building-tiny.
# vloc-synth publishes the whole folder at once, so any file in it means it is complete; the
# stages depend on the mapping's camera records (DATASET_READY), which a user's own kapture
# dataset has too.
DATASET_RECORDS = $(DATASET)/$(MAPPING_PART)/sensors/records_camera.txt
DATASET_READY = $(DATASET_RECORDS) $(RUN)/dataset.json

# The run's record of its dataset: the summary, and the geo origin every stage then reads
# (RUN_GEO_ORIGIN in Makefile.eval; docs/OUTDOOR.md "Geotags of real collections").
$(RUN)/dataset.json: $(DATASET_RECORDS) | $(VLOC_DATASET_INFO)
	@mkdir -p $(@D)
	$(VLOC_DATASET_INFO) $(DATASET_PART_FLAGS) $(if $(GEO_ORIGIN),--geo-origin $(GEO_ORIGIN)) \
	  --skip-file-check --json $@ --write-geo-origin $(RUN_GEO_ORIGIN) > /dev/null
$(DATA)/%/mapping/sensors/records_camera.txt: | $(VLOC_SYNTH)
	$(VLOC_SYNTH) --scene $(firstword $(subst -, ,$*)) --size $(lastword $(subst -, ,$*)) \
	  --seed $(SEED) --output $(DATA)/$* --overwrite
$(DATA)/%: $(DATA)/%/mapping/sensors/records_camera.txt ;

# Shard suffixes for SHARDS > 1: ".shard-K-of-N".
SHARD_IDS := $(shell seq 0 $$(( $(SHARDS) - 1 )))
shard_path = $(basename $(1)).shard-$(2)-of-$(SHARDS)$(suffix $(1))
