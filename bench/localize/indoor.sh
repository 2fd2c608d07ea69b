#!/usr/bin/env bash
# Indoor pose estimation benchmark (thesis Sec. 4.3.3-4.3.4, Tab. 4.3): SparsePE, DensePE and
# DensePV (vloc-verify) on the
# small synthetic building through Makefile.eval (generated if absent), then the per-query time
# of each stage and the candidate oracle (best of the top-10) beside the chosen pose.
#   bash bench/localize/indoor.sh [DATASET=data/building-small] [OUT=out]
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
dataset="${1:-data/building-small}"
out="${2:-out}"
cd "$root"
make -f Makefile.eval DATASET="$dataset" OUT="$out" PIPELINES="indoor-sparse indoor-dense indoor-pv"
run="$out/$(basename "$dataset")-default"
echo
echo "== candidates: chosen (most PnP inliers) vs oracle (some usable candidate), at 10 deg"
/usr/bin/python3 bench/localize/candidates_oracle.py "$dataset/ground_truth/query_poses.txt" \
  SparsePE="$run/indoor-sparse/lr-rgbd.jsonl" DensePE="$run/indoor-dense/lr-rgbd.jsonl"
echo
echo "== online seconds per query (wall, 2 threads): rerank + rgbd pose estimation"
for p in sparse dense; do
  /usr/bin/python3 - "$run/indoor-$p" "$p" <<'PY'
import json, sys
d, p = sys.argv[1], sys.argv[2]
def prov(f):
    with open(f) as fh:
        return json.load(fh)
r = prov(d + "/rerank.txt.prov.json")
l = prov(d + "/lr-rgbd.jsonl.prov.json")
n = l["counts"]["queries"]
rw, lw = r["wall_seconds"] / n, l["wall_seconds"] / n
print("%-7s rerank %.3f s + pose %.3f s = %.3f s per query; peak %d MB / %d MB"
      % (p, rw, lw, rw + lw, r["peak_rss_bytes"] / 2**20, l["peak_rss_bytes"] / 2**20))
PY
done
