#!/usr/bin/env bash
# Street captures (docs/OUTDOOR.md, "Street captures"): generates data/street-small if absent
# (vloc-synth --scene street: a hand-held walk, forward motion, phone GPS on the database), runs
# the outdoor chain with the street presets through Makefile.eval and prints the comparison
# table, then the street targets (street_summary.py): the share of queries localized through a
# local model, their median 2D error against the database GPS noise, and how many local models
# have the right shape.
#   bash bench/localize/street.sh [OUT=out]        (about 40 minutes on 2 cores; 1.9 GB of
#   chunklets for SR-SfM-init-gps-vs)
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
out="${1:-out}"
cd "$root"
dataset=data/street-small
make -f Makefile.eval DATASET="$dataset" OUT="$out" \
  PIPELINES="outdoor outdoor-sfm-init outdoor-street" ${NOBUILD:+NOBUILD=1} ${BUILD:+BUILD=$BUILD}
r="$out/street-small-default/densevlad"
echo
/usr/bin/python3 bench/localize/street_summary.py "$dataset" \
  SR-SfM-init="$r/lr-sfm-init.5dof.txt" SR-SfM-forward="$r/lr-sfm-forward.4dof-gps.txt" \
  SR-SfM-init-fallback="$r/lr-sfm-init-fallback.4dof-gps.txt" \
  SR-SfM-init-gps="$r/lr-sfm-init-gps.4dof-gps.txt" \
  SR-SfM-init-gps-vs="$r/lr-sfm-init-gps-vs.4dof-gps.txt" \
  "$r/lr-sfm-forward.jsonl" "$r/lr-sfm-init-fallback.jsonl" "$r/lr-sfm-init-gps.jsonl" \
  "$r/lr-sfm-init-gps-vs.jsonl"
