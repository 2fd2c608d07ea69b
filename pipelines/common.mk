# Shared variables and rules of every pipeline (included by Makefile.eval).
# Stage binaries live in $(BUILD)/stages/<stage>/vloc-<stage>.

VLOC_DATASET_INFO := $(BUILD)/stages/dataset_info/vloc-dataset-info

# A dataset summary with its provenance sidecar. DATASET must name a kapture dataset.
$(OUT)/info.json: $(VLOC_DATASET_INFO)
	@test -n "$(DATASET)" || { echo "set DATASET=path/to/kapture"; exit 2; }
	$(VLOC_DATASET_INFO) --config configs/dataset-info/default.toml --dataset $(DATASET) --json $@
