#!/usr/bin/env bash
# SfM init. on GPS-noisy database poses, on real photographs: the twelve Lund door photos
# (tests/data/lund_door), nine as the database at their reference poses moved by 0.5 per axis
# and turned by 2 deg (tests/support/make_lund_door_dataset.py; the photos are 0.85-1.55
# apart), three as queries, through vloc's chain (bench/localize/lund_door.sh: extract, rerank,
# local-reconstruct, geo-register, evaluate). With the poses fixed (sfm-init.toml) the queries
# inherit the noise; adjusted under their geotags as priors (sfm-init-gps.toml) every query is
# placed closer to its reference pose than the database geotags are to theirs, through its
# local model, at half the fixed poses' median error or better.
source "$(dirname "$0")/lib.sh"
SRC="$(cd "$(dirname "$0")/../.." && pwd)"
expect_exit 0 bash "$SRC/bench/localize/lund_door.sh" "$BUILD_DIR" "$WORK/lund" 0.5 2 1
echo "$OUT"
read -r _ local_fixed med_fixed _ _ < <(grep '^sfm-init ' <<<"$OUT")
read -r _ local_gps med_gps max_gps rot_gps < <(grep '^sfm-init-gps ' <<<"$OUT")
read -r _ noise < <(grep '^noise ' <<<"$OUT")
CHECKS=$((CHECKS + 1))
[[ "$local_fixed" == 3 && "$local_gps" == 3 ]] ||
  fail "every query through its local model expected: $OUT"
CHECKS=$((CHECKS + 1))
grep -q '"pose_prior_ba"' "$WORK/lund/sfm-init-gps.jsonl" || fail "no pose_prior_ba record"
CHECKS=$((CHECKS + 1))
awk -v m="${max_gps:-9}" -v n="${noise:-0}" 'BEGIN {exit !(m < n)}' ||
  fail "pose priors: a query error $max_gps not below the geotags' median error $noise"
CHECKS=$((CHECKS + 1))
awk -v r="${rot_gps:-9}" 'BEGIN {exit !(r < 1)}' || fail "pose priors: rotation error $rot_gps deg >= 1"
CHECKS=$((CHECKS + 1))
awk -v g="${med_gps:-9}" -v f="${med_fixed:-0}" 'BEGIN {exit !(2 * g < f)}' ||
  fail "pose priors: median error $med_gps not half of the fixed poses' $med_fixed"
finish
