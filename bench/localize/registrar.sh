#!/usr/bin/env bash
# SR-SfM init.: who registers the query into the triangulated local model (docs/OUTDOOR.md).
# Reruns vloc-local-reconstruct on one run's re-ranked shortlists with each --registrar (p3p as
# the preset has it, refined with a Cauchy loss at 1 px, and with the Huber loss; p3p with
# --two-view-tracks), one after another, then geo-register (5dof) and one evaluation table, the
# per-query wall time of each row and its status counts.
#   bash bench/localize/registrar.sh [DATASET=data/city-small] [OUT=out]
#   SHARD=0/10 bash bench/localize/registrar.sh ...   (a tenth of the queries, a quick look: the
#   recall then counts the other queries as failures)
# The run folder must exist: make -f Makefile.eval PIPELINES="outdoor outdoor-sfm-init".
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
dataset="${1:-data/city-small}"
out="${2:-out}"
cd "$root"
run="$out/$(basename "$dataset")-default"
r="$run/densevlad"
bin=build/stages
work="$run/bench-registrar"
for f in "$r/rerank.txt" "$r/rerank.matches.h5" "$r/rerank.sr.txt" "$run/sift-query.h5"; do
  [[ -s "$f" ]] || { echo "missing $f: run make -f Makefile.eval DATASET=$dataset OUT=$out PIPELINES=\"outdoor outdoor-sfm-init\" first" >&2; exit 2; }
done
mkdir -p "$work"
# The P3P rows keep the preset's guided and direct matching; image_registrator has neither.
rows=(colmap:"--registrar colmap --guided-matching-px 0 --direct-matching-ratio 0"
      p3p-huber:"--registrar p3p --pnp-refine-cauchy-px 0"
      p3p:"--registrar p3p" colmap-then-p3p:"--registrar colmap-then-p3p"
      p3p+2view:"--registrar p3p --two-view-tracks")
methods=()
for row in "${rows[@]}"; do
  label="${row%%:*}"; flags="${row#*:}"
  models="$work/lr-$label.jsonl"
  [[ -z "${SHARD:-}" ]] || models="$work/lr-$label.shard-${SHARD%/*}-of-${SHARD#*/}.jsonl"
  echo "== $label ($flags)" >&2
  # shellcheck disable=SC2086
  "$bin/local_reconstruct/vloc-local-reconstruct" --config configs/local-reconstruct/sfm-init.toml \
    --dataset "$dataset" --pairs "$r/rerank.txt" --query-features "$run/sift-query.h5" \
    --database-features "$run/sift-mapping.h5" --matches "$r/rerank.matches.h5" \
    --anchor-poses "$r/rerank.sr.txt" $flags ${SHARD:+--shard "$SHARD"} --overwrite \
    -o "$work/lr-$label.jsonl"
  "$bin/geo_register/vloc-geo-register" --config configs/geo-register/5dof.toml --dataset "$dataset" \
    --models "$models" --fallback-poses "$r/rerank.sr.txt" -o "$work/lr-$label.5dof.txt"
  methods+=(--method "SR-SfM-init $label=$work/lr-$label.5dof.txt")
done
echo
"$bin/evaluate/vloc-evaluate" --config configs/evaluate/default.toml --dataset "$dataset" \
  "${methods[@]}" -o "$work/report" --title "SR-SfM init.: query registrars" | sed -n '1,/^$/p'
echo "== per query: wall seconds of local-reconstruct, statuses, phases"
for row in "${rows[@]}"; do
  label="${row%%:*}"
  models="$work/lr-$label.jsonl"
  [[ -z "${SHARD:-}" ]] || models="$work/lr-$label.shard-${SHARD%/*}-of-${SHARD#*/}.jsonl"
  /usr/bin/python3 - "$models" "$label" <<'PY'
import collections, json, sys
path, label = sys.argv[1], sys.argv[2]
prov = json.load(open(path + ".prov.json"))
recs = [json.loads(l) for l in open(path) if l.strip() and not l.startswith("#")]
recs = [r for r in recs if "name" in r]
n = len(recs)
phase = lambda k: sum(r["seconds"].get(k, 0) for r in recs) / n
status = collections.Counter(r["status"] for r in recs)
by = collections.Counter(r.get("registered_by", "-") for r in recs if r["status"] == "registered")
print("%-16s %.3f s/query (matching %.3f, reconstruction %.3f); peak %d MB; %s; registered by %s"
      % (label, prov["wall_seconds"] / n, phase("matching"), phase("reconstruction"),
         prov["peak_rss_bytes"] / 2**20, dict(status), dict(by)))
PY
done
