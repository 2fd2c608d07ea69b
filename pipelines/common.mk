# Shared variables and rules of every pipeline (included by Makefile.eval).
# Stage binaries live in $(BUILD)/stages/<stage>/vloc-<stage>.

VLOC_DATASET_INFO := $(BUILD)/stages/dataset_info/vloc-dataset-info

# A dataset summary with its provenance sidecar. DATASET must name a kapture dataset.
$(OUT)/info.json: | build
	@test -n "$(DATASET)" || { echo "set DATASET=path/to/kapture"; exit 2; }
	$(VLOC_DATASET_INFO) --config configs/dataset-info/default.toml --dataset $(DATASET) --json $@

VLOC_SYNTH := $(BUILD)/stages/synth/vloc-synth

# Synthetic datasets: data/<scene>-<size>, e.g. data/city-small, data/building-tiny.
$(DATA)/%/README.md: | build
	$(VLOC_SYNTH) --scene $(firstword $(subst -, ,$*)) --size $(lastword $(subst -, ,$*)) \
	  --seed $(SEED) --output $(DATA)/$* --overwrite
$(DATA)/%: $(DATA)/%/README.md ;
.PRECIOUS: $(DATA)/%/README.md
