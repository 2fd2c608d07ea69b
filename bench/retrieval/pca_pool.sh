#!/usr/bin/env bash
# DenseVLAD with PCA whitening to 4096 dimensions (thesis Sec. 3.3.1), reachable only with more
# training images than one city has (PCA keeps at most images - 1): the PCA trained on the
# mapping images of three other cities pooled (vloc-synth city small, seeds 2-4: 5328 images;
# vloc-train --pca-dataset repeated), against the model trained on the database's own 1776
# images (1775 dimensions). Prints the recall@N of both (bench_retrieval_recall), the PCA's
# dimensions and the training time and peak memory. Outputs already in OUT are reused.
#
#   bench/retrieval/pca_pool.sh [DATASET=data/city-small] [OUT=out/bench-pca-pool]
#     (about 45 minutes on 2 cores: three cities generated, 5328 VLADs, a 5328 x 5328 PCA)
set -euo pipefail
DATASET="${1:-data/city-small}"
OUT="${2:-out/bench-pca-pool}"
BUILD="${BUILD:-build}"
B="$BUILD/stages"
mkdir -p "$OUT"
[[ -f "$DATASET/README.md" ]] || make -f Makefile.eval "$DATASET"
source "$(dirname "$0")/../lib.sh"
pool=()
for seed in 2 3 4; do
  d="$OUT/city-small-s$seed"
  once "$d/README.md" "$B/synth/vloc-synth" --scene city --size small --seed $seed --gps-sigma-m 50 \
    --output "$d" --log-level warning
  pool+=(--pca-dataset "$d")
done
once "$OUT/model-own.h5" T "train (own PCA)" "$B/train/vloc-train" --config configs/train/default.toml \
  --dataset "$DATASET" -o "$OUT/model-own.h5" --log-level warning
once "$OUT/model-pool.h5" T "train (pooled PCA)" "$B/train/vloc-train" --config configs/train/default.toml \
  --dataset "$DATASET" "${pool[@]}" --pca-images 0 -o "$OUT/model-pool.h5" --log-level warning
for model in own pool; do
  for part in mapping query; do
    once "$OUT/$model-$part.h5" "$B/extract/vloc-extract" --config configs/extract-densevlad/default.toml \
      --dataset "$DATASET" --part $part --feature densevlad --model "$OUT/model-$model.h5" \
      -o "$OUT/$model-$part.h5" --log-level warning
  done
  once "$OUT/$model-shortlist.txt" "$B/retrieve/vloc-retrieve" --config configs/retrieve/densevlad.toml \
    --database "$OUT/$model-mapping.h5" --queries "$OUT/$model-query.h5" --dataset "$DATASET" \
    -o "$OUT/$model-shortlist.txt" --log-level warning
done
for model in own pool; do
  dims=$(/usr/bin/python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['counts']['dims'])" \
    "$OUT/model-$model.h5.prov.json")
  echo "PCA $model ($dims dims): $("$BUILD/bench/retrieval/bench_retrieval_recall" "$DATASET" "$OUT/$model-shortlist.txt")"
done
