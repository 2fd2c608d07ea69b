#!/usr/bin/env bash
# SfM init. on noisy database poses, real photographs (docs/OUTDOOR.md, "Street captures"): the
# Lund door dataset of tests/data/lund_door with its database poses moved by SIGMA per axis and
# turned by SIGMA_DEG (tests/support/make_lund_door_dataset.py), localized by vloc's chain
# (extract, rerank over every database image, local-reconstruct, geo-register, evaluate) with
# the poses fixed (sfm-init) and adjusted under their geotags (sfm-init-gps, the prior sigma =
# SIGMA). Prints lund_door_errors.py's lines: per method the queries through a local model,
# median / largest position error, largest rotation error; the geotags' median error.
#   bash bench/localize/lund_door.sh BUILD WORK [SIGMA=0.5] [SIGMA_DEG=2] [SEED=1]
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
bin="$1/stages" work="$2" sigma="${3:-0.5}" sigma_deg="${4:-2}" seed="${5:-1}"
data="$work/data"
mkdir -p "$work"
/usr/bin/python3 "$root/tests/support/make_lund_door_dataset.py" "$root/tests/data/lund_door" \
  "$data" "$sigma" "$sigma_deg" "$seed"
quiet() { "$@" >"$work/log" 2>&1 || { cat "$work/log" >&2; exit 1; }; }
for part in mapping query; do
  quiet "$bin/extract/vloc-extract" --config "$root/configs/extract-sift/default.toml" \
    --dataset "$data" --part $part --feature sift -o "$work/sift-$part.h5" --overwrite
done
{
  echo "# vloc format: vloc.pairs 1"
  for q in 3 6 9; do
    for d in 1 2 4 5 7 8 10 11 12; do printf "query/dsc_%04d.jpg mapping/dsc_%04d.jpg 1\n" $q $d; done
  done
} >"$work/pairs.txt"
features=(--query-features "$work/sift-query.h5" --database-features "$work/sift-mapping.h5")
quiet "$bin/rerank/vloc-rerank" --dataset "$data" --pairs "$work/pairs.txt" "${features[@]}" \
  -o "$work/rerank.txt" --overwrite
methods=() models=()
for preset in sfm-init sfm-init-gps; do
  prior=0
  [[ $preset == sfm-init-gps ]] && prior="$sigma"
  quiet "$bin/local_reconstruct/vloc-local-reconstruct" \
    --config "$root/configs/local-reconstruct/$preset.toml" --database-pose-sigma-m "$prior" \
    --database-pose-sigma-deg "$sigma_deg" --dataset "$data" --pairs "$work/rerank.txt" \
    "${features[@]}" --matches "$work/rerank.matches.h5" --anchor-poses "$work/rerank.sr.txt" \
    -o "$work/$preset.jsonl" --overwrite
  quiet "$bin/geo_register/vloc-geo-register" --models "$work/$preset.jsonl" --dataset "$data" \
    --fallback-poses "$work/rerank.sr.txt" -o "$work/$preset.poses.txt"
  methods+=(-m "$preset=$work/$preset.poses.txt") models+=("$preset=$work/$preset.jsonl")
done
quiet "$bin/evaluate/vloc-evaluate" --dataset "$data" "${methods[@]}" \
  --thresholds "0.5,1;1,2;2,5" -o "$work/report"
/usr/bin/python3 "$root/bench/localize/lund_door_errors.py" "$data" "$work/report/errors.csv" \
  "${models[@]}"
