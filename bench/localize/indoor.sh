#!/usr/bin/env bash
# Indoor pose estimation benchmark (thesis Sec. 4.3.3-4.4, Tabs. 4.3 and 4.8): SparsePE, DensePE
# and the pose-verification variants of vloc-verify (DensePV, DenseNV, DensePNV, +S, with and
# without the scan graph) on the small synthetic building through Makefile.eval (generated if
# absent), then the per-query time of each stage, the candidate oracle (best of the top-10)
# beside the chosen pose, the share of queries whose shortlists hold an image that sees them
# (retrieval top-100 against the re-ranked top-10), per verification variant its cost and
# rendered coverage, and how precise the sparse and dense correspondences are at the true pose.
#   bash bench/localize/indoor.sh [DATASET=data/building-small] [OUT=out]
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
dataset="${1:-data/building-small}"
out="${2:-out}"
cd "$root"
make -f Makefile.eval DATASET="$dataset" OUT="$out" PIPELINES="indoor-sparse indoor-dense indoor-pv indoor-pnv indoor-semantic indoor-graph indoor-warp"
run="$out/$(basename "$dataset")-default"
echo
echo "== candidates: chosen (most PnP inliers) vs oracle (some usable candidate), at 10 deg"
/usr/bin/python3 bench/localize/candidates_oracle.py "$dataset/ground_truth/query_poses.txt" \
  SparsePE="$run/indoor-sparse/lr-rgbd.jsonl" DensePE="$run/indoor-dense/lr-rgbd.jsonl" \
  DensePE-20="$run/indoor-dense/lr-rgbd-20.jsonl" DensePE-warp="$run/indoor-dense/lr-rgbd-warp.jsonl"
echo
echo "== where queries are lost: a database image that sees the query among the first K"
/usr/bin/python3 bench/localize/indoor_overlap.py "$dataset" \
  retrieval="$run/densevlad/shortlist.txt" rerank-sparse="$run/indoor-sparse/rerank.txt" \
  rerank-dense="$run/indoor-dense/rerank.txt"
echo
echo "== online seconds per query (wall, 2 threads): rerank + rgbd pose estimation"
for p in sparse dense dense-warp; do
  /usr/bin/python3 - "$run/indoor-${p%-warp}" "$p" <<'PY'
import json, sys
d, p = sys.argv[1], sys.argv[2]
def prov(f):
    with open(f) as fh:
        return json.load(fh)
r = prov(d + "/rerank.txt.prov.json")
l = prov(d + ("/lr-rgbd-warp.jsonl.prov.json" if p.endswith("-warp") else "/lr-rgbd.jsonl.prov.json"))
n = l["counts"]["queries"]
rw, lw = r["wall_seconds"] / n, l["wall_seconds"] / n
print("%-10s rerank %.3f s + pose %.3f s = %.3f s per query; peak %d MB / %d MB"
      % (p, rw, lw, rw + lw, r["peak_rss_bytes"] / 2**20, l["peak_rss_bytes"] / 2**20))
PY
done
echo
echo "== pose verification: per variant, seconds per query and per candidate, rendered coverage"
/usr/bin/python3 - "$run/indoor-dense" <<'PY'
import glob, json, os, sys
d = sys.argv[1]
print("%-16s %8s %12s %9s %9s %8s" % ("variant", "s/query", "thread-s/cand", "coverage", "scans", "peak MB"))
for details in sorted(glob.glob(d + "/verify-*.details.jsonl")):
    variant = os.path.basename(details)[len("verify-"):-len(".details.jsonl")]
    with open(details) as f:
        records = [json.loads(line) for line in f][1:]
    with open(details + ".prov.json") as f:
        prov = json.load(f)
    cands = [c for r in records for c in r["candidates"] if c.get("status") in ("scored", "empty_rendering")]
    cover = sum(c["coverage"] for c in cands) / max(1, len(cands))
    scans = sum(c.get("scans", 1) for c in cands) / max(1, len(cands))
    threads = 2
    per_cand = prov["phase_seconds"]["render_and_score"] * threads / max(1, len(cands))
    print("%-16s %8.2f %12.3f %8.1f%% %9.2f %8d" % (variant, prov["wall_seconds"] / max(1, len(records)),
          per_cand, 100 * cover, scans, prov["peak_rss_bytes"] / 2**20))
PY
echo
echo "== correspondence precision: PnP inliers of the candidates at the query's place, projected"
echo "   at the true query pose (the pipelines' shortlists and presets, rerun with --correspondences)"
corr="$run/correspondences"
for p in sparse dense; do
  f=$([[ $p == sparse ]] && echo sift || echo dense)
  if [[ ! -f "$corr/$p.jsonl" ]]; then
    rm -rf "$corr/$p" "$corr/$p.jsonl"*
    build/stages/local_reconstruct/vloc-local-reconstruct --config configs/local-reconstruct/rgbd-$p.toml \
      --dataset "$dataset" --pairs "$run/indoor-$p/rerank.txt" --query-features "$run/$f-query.h5" \
      --database-features "$run/$f-mapping.h5" --anchor-poses "$run/indoor-$p/rerank.sr.txt" \
      -o "$corr/$p.jsonl" --correspondences "$corr/$p" --log-level warning
  fi
done
abs() { [[ $1 == /* ]] && echo "$1" || echo "$root/$1"; }
c="$(abs "$corr")"
(cd bench/localize && /usr/bin/python3 correspondence_error.py "$(abs "$dataset")" \
  SparsePE="$c/sparse,$c/sparse.jsonl" DensePE="$c/dense,$c/dense.jsonl")
