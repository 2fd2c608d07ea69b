#!/usr/bin/env bash
# Chapter-2 matching benchmarks (thesis Tabs. 2.2 / 2.3, Figs. 2.4a / 2.13) on vloc-synth's
# exact-ground-truth scenes; prints the tables and writes CSV, plots and match pictures.
#
#   bench/matching/run.sh [OUT=out/bench-matching] [PANORAMAS=4]
#
#   1. slants (800 x 600, 0..70 deg): SIFT / RootSIFT, ASIFT-style view synthesis, Mahalanobis
#      per-feature and common, with all chunklets of the target (accuracy)
#   2. the same with as many chunklets as the target has SIFT features (matching time at an
#      equal number of database features, thesis Tab. 2.3)
#   3. panoramas (2048 x 1024, full resolution): SIFT vs PR n = 2, 3, 4 against the rotation
#      about a horizontal axis, 20..160 deg
#      (at the thesis's 2896 x 1448, eight panoramas, halves apart: thesis_resolution.sh)
#   4. the same with the mutual nearest-neighbour check added for every method, PR n = 4, 6, 8
#   5. relative pose of 20 panorama pairs 2-10 m apart (1024 x 512, any rotation): SIFT vs PR
#      n = 2, 3, 4, the essential matrix on bearings (what vloc-rerank verifies panoramas with)
# Generated data in OUT is reused (delete it to regenerate).
set -euo pipefail
OUT="${1:-out/bench-matching}"
PANORAMAS="${2:-4}"
BUILD="${BUILD:-build}"
SYNTH="$BUILD/stages/synth/vloc-synth"
BENCH="$BUILD/bench/matching/bench_matching"
source "$(dirname "$0")/../lib.sh"
mkdir -p "$OUT"
[[ -f "$OUT/slants-data/README.md" ]] ||
  "$SYNTH" --scene slants --size small -o "$OUT/slants-data" --log-level warning
[[ -f "$OUT/panorama-pairs-data/README.md" ]] ||
  T "render 20 panorama pairs (1024 x 512)" "$SYNTH" --scene panoramas --size small \
    -o "$OUT/panorama-pairs-data" --log-level warning
[[ -f "$OUT/panoramas-data/README.md" ]] ||
  T "render $PANORAMAS panorama pairs" "$SYNTH" --scene panoramas --size large \
    --panorama-pairs "$PANORAMAS" -o "$OUT/panoramas-data" --log-level warning
echo "== slants, all chunklets =="
T "slants" "$BENCH" slants --dir "$OUT/slants-data" --out "$OUT/slants" --chunklet-budget 0
echo
echo "== slants, chunklets = the target's SIFT features (equal database size: timing) =="
T "slants (equal)" "$BENCH" slants --dir "$OUT/slants-data" --out "$OUT/slants-equal" \
  --chunklet-budget 1
echo
echo "== panoramas =="
T "panoramas" "$BENCH" panoramas --dir "$OUT/panoramas-data" --out "$OUT/panoramas" \
  --images "$PANORAMAS"
echo
echo "== panoramas, ratio 0.7 and mutual nearest neighbours; PR n = 4, 6, 8 =="
T "panoramas (mutual)" "$BENCH" panoramas --dir "$OUT/panoramas-data" --out "$OUT/panoramas-mutual" \
  --images "$PANORAMAS" --mutual --rotations 4,6,8
echo
echo "== panorama pairs: relative pose from the essential matrix on bearings =="
T "panorama pairs" "$BENCH" pairs --dir "$OUT/panorama-pairs-data" --out "$OUT/panorama-pairs"
