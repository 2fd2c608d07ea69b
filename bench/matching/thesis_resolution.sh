#!/usr/bin/env bash
# PR against SIFT at the thesis's panorama resolution (Sec. 2.2.3: 2896 x 1448; run.sh's
# panoramas are 2048 x 1024, where the 0.1 deg criterion is 0.57 px instead of 0.80 px).
# Renders PANORAMAS pairs with vloc-synth --panorama-width 2896 (the same poses as run.sh's
# panoramas), then prints, for all panoramas and for each half (the second half of 8 was held
# out from every earlier choice of settings), precision and correct matches against the
# rotation angle:
#   1. ratio 0.7 and the mutual check (every method), PR n = 6
#   2. ratio 0.7 alone (the thesis's matching), PR n = 4 and 6
#
#   bench/matching/thesis_resolution.sh [OUT=out/bench-matching-2896] [PANORAMAS=8]
#   (about 65 minutes on 2 cores for 8 panoramas; 2.2 GB peak)
# Generated data in OUT is reused (delete it to regenerate).
set -euo pipefail
OUT="${1:-out/bench-matching-2896}"
PANORAMAS="${2:-8}"
BUILD="${BUILD:-build}"
SYNTH="$BUILD/stages/synth/vloc-synth"
BENCH="$BUILD/bench/matching/bench_matching"
GROUPS_PY="$(dirname "$0")/panorama_groups.py"
source "$(dirname "$0")/../lib.sh"
mkdir -p "$OUT"
[[ -f "$OUT/panoramas-data/README.md" ]] ||
  T "render $PANORAMAS panorama pairs (2896 x 1448)" "$SYNTH" --scene panoramas --size large \
    --panorama-pairs "$PANORAMAS" --panorama-width 2896 -o "$OUT/panoramas-data" \
    --log-level warning
half=$((PANORAMAS / 2))
groups=("0-$((PANORAMAS - 1))")
((half > 0 && PANORAMAS > 1)) && groups+=("0-$((half - 1))" "$half-$((PANORAMAS - 1))")
echo "== panoramas 2896 x 1448, ratio 0.7 and mutual nearest neighbours; PR n = 6 =="
T "panoramas 2896 (mutual)" "$BENCH" panoramas --dir "$OUT/panoramas-data" \
  --out "$OUT/panoramas-mutual" --images "$PANORAMAS" --mutual --rotations 6
/usr/bin/python3 "$GROUPS_PY" "$OUT/panoramas-mutual/panoramas.csv" "${groups[@]}"
echo "== panoramas 2896 x 1448, ratio 0.7 (the thesis's matching); PR n = 4, 6 =="
T "panoramas 2896" "$BENCH" panoramas --dir "$OUT/panoramas-data" --out "$OUT/panoramas" \
  --images "$PANORAMAS" --rotations 4,6
/usr/bin/python3 "$GROUPS_PY" "$OUT/panoramas/panoramas.csv" "${groups[@]}"
