#!/usr/bin/env bash
# The indoor comparison on more queries (docs/INDOOR.md, "300 queries"): building-small's
# database with N queries (vloc-synth --queries N: the database byte for byte the same, the
# first 100 queries building-small's own), generated if absent, then SparsePE, DensePE and the
# warp-refined DensePE / DensePV / DensePNV through Makefile.eval, then the same rows on the
# queries beyond building-small's first 100 alone.
#   bash bench/localize/indoor_queries.sh [N=300] [OUT=out]     (about 36 minutes for 300)
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
n="${1:-300}"
out="${2:-out}"
cd "$root"
dataset="data/building-small-q$n"
if [[ ! -f "$dataset/synth.json" ]]; then
  make -f Makefile.eval build >/dev/null
  build/stages/synth/vloc-synth --scene building --size small --queries "$n" -o "$dataset"
fi
make -f Makefile.eval DATASET="$dataset" OUT="$out" PIPELINES="indoor-sparse indoor-dense indoor-warp"
run="$out/$(basename "$dataset")-default"
echo
echo "== the queries beyond building-small's first 100 (0.25 / 0.5 / 1 m at 10 deg, queries)"
/usr/bin/python3 - "$dataset/ground_truth/query_poses.txt" \
  SparsePE="$run/indoor-sparse/lr-rgbd.poses.txt" DensePE="$run/indoor-dense/lr-rgbd.poses.txt" \
  DensePE-warp="$run/indoor-dense/lr-rgbd-warp.poses.txt" \
  DensePV-warp="$run/indoor-dense/verify-pv-warp.txt" \
  DensePNV-warp="$run/indoor-dense/verify-pnv-warp.txt" <<'PY'
import math, os, sys
sys.path.insert(0, os.path.join("bench", "georegister"))
from up_vector import centre, read_poses, rotation_error_deg
truth = read_poses(sys.argv[1])
new = sorted(truth)[100:]
for arg in sys.argv[2:]:
    label, path = arg.split("=", 1)
    poses = read_poses(path)
    hits = [sum(n in poses and math.dist(centre(poses[n]), centre(truth[n])) <= t and
                rotation_error_deg(poses[n], truth[n]) <= 10 for n in new) for t in (0.25, 0.5, 1.0)]
    print(f"{label:<14} {hits[0]:>4} {hits[1]:>4} {hits[2]:>4}   of {len(new)}")
PY
