#!/usr/bin/env bash
# Retrieval benchmark (issue: extract/train/retrieve): DenseVLAD on a synthetic city —
# recall@N with and without the GPS prior, extraction seconds per image, retrieval ms per
# query, memory of the database descriptors.
#
#   bench/retrieval/run.sh [DATASET=data/city-small] [OUT=out/bench-retrieval]
set -euo pipefail
DATASET="${1:-data/city-small}"
OUT="${2:-out/bench-retrieval}"
BUILD="${BUILD:-build}"
B="$BUILD/stages"
mkdir -p "$OUT"
[[ -f "$DATASET/README.md" ]] || make -f Makefile.eval "$DATASET"
/usr/bin/time -f "train: %e s wall, %M kB peak" "$B/train/vloc-train" --dataset "$DATASET" -o "$OUT/model.h5" --log-level warning
for part in mapping query; do
  /usr/bin/time -f "extract $part: %e s wall, %M kB peak" "$B/extract/vloc-extract" --dataset "$DATASET" \
    --part "$part" --feature densevlad --model "$OUT/model.h5" -o "$OUT/$part.h5" --overwrite --log-level warning
done
"$B/retrieve/vloc-retrieve" --database "$OUT/mapping.h5" --queries "$OUT/query.h5" -o "$OUT/pairs.txt" --log-level warning
"$B/retrieve/vloc-retrieve" --database "$OUT/mapping.h5" --queries "$OUT/query.h5" -o "$OUT/pairs_gps150.txt" \
  --gps-radius-m 150 --dataset "$DATASET" --log-level warning
"$B/retrieve/vloc-retrieve" --database "$OUT/mapping.h5" --queries "$OUT/query.h5" -o "$OUT/pairs_gps75.txt" \
  --gps-radius-m 75 --dataset "$DATASET" --log-level warning
echo
echo "== recall (correct: within 25 m and viewing directions within 60 deg) =="
"$BUILD/bench/retrieval/bench_retrieval_recall" "$DATASET" "$OUT/pairs.txt" "DenseVLAD"
"$BUILD/bench/retrieval/bench_retrieval_recall" "$DATASET" "$OUT/pairs_gps150.txt" "DenseVLAD + GPS prior 150 m"
"$BUILD/bench/retrieval/bench_retrieval_recall" "$DATASET" "$OUT/pairs_gps75.txt" "DenseVLAD + GPS prior 75 m"
echo
echo "== speed and memory (from the provenance sidecars) =="
/usr/bin/python3 - "$OUT" <<'PY'
import json, sys
out = sys.argv[1]
for part in ("mapping", "query"):
    p = json.load(open(f"{out}/{part}.h5.prov.json"))
    print(f"extract {part}: {p['counts']['images']} images, {p['notes']['seconds_per_image']:.3f} s per image per thread, "
          f"{p['wall_seconds']:.1f} s wall, peak {p['peak_rss_bytes'] / 1e6:.0f} MB")
r = json.load(open(f"{out}/pairs.txt.prov.json"))
print(f"retrieve: {r['counts']['queries']} queries x {r['counts']['database_images']} images, "
      f"{r['notes']['ms_per_query']:.3f} ms per query, database descriptors {r['counts']['database_bytes'] / 1e6:.1f} MB")
PY
