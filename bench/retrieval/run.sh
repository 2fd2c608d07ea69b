#!/usr/bin/env bash
# Retrieval benchmark (issue: extract/train/retrieve) on a synthetic city: recall@N of
# DenseVLAD, BoW with Hamming embedding (Disloc family) and FAISS, with and without the GPS
# prior; extraction seconds per image, retrieval ms per query, memory of the database
# descriptors / inverted file / FAISS index. Outputs already in OUT are reused (delete OUT to
# rerun everything).
#
#   bench/retrieval/run.sh [DATASET=data/city-small] [OUT=out/bench-retrieval]
#
# For the 10^6-image FAISS numbers (generated descriptors) see bench/retrieval/faiss_scale.sh.
set -euo pipefail
DATASET="${1:-data/city-small}"
OUT="${2:-out/bench-retrieval}"
BUILD="${BUILD:-build}"
B="$BUILD/stages"
WORDS="${WORDS:-4096}"
mkdir -p "$OUT"
[[ -f "$DATASET/README.md" ]] || make -f Makefile.eval "$DATASET"
source "$(dirname "$0")/../lib.sh"

once "$OUT/model.h5" T "train densevlad" "$B/train/vloc-train" --dataset "$DATASET" -o "$OUT/model.h5" --log-level warning
once "$OUT/bow-model.h5" T "train bow ($WORDS words)" "$B/train/vloc-train" --dataset "$DATASET" --type bow \
  --words "$WORDS" --codebook-images 300 --descriptors-per-image 500 --kmeans-iterations 10 \
  --max-keypoints 4096 -o "$OUT/bow-model.h5" --log-level warning
for part in mapping query; do
  once "$OUT/$part.h5" T "extract densevlad $part" "$B/extract/vloc-extract" --dataset "$DATASET" \
    --part "$part" --feature densevlad --model "$OUT/model.h5" -o "$OUT/$part.h5" --log-level warning
  once "$OUT/bow-$part.h5" T "extract bow $part" "$B/extract/vloc-extract" --dataset "$DATASET" \
    --part "$part" --feature bow --model "$OUT/bow-model.h5" -o "$OUT/bow-$part.h5" --log-level warning
done
R() { "$B/retrieve/vloc-retrieve" --log-level warning --dataset "$DATASET" "$@"; }
R --database "$OUT/mapping.h5" --queries "$OUT/query.h5" -o "$OUT/pairs.txt"
R --database "$OUT/mapping.h5" --queries "$OUT/query.h5" -o "$OUT/pairs_gps150.txt" --gps-radius-m 150
R --database "$OUT/mapping.h5" --queries "$OUT/query.h5" -o "$OUT/pairs_gps75.txt" --gps-radius-m 75
R --database "$OUT/mapping.h5" --queries "$OUT/query.h5" -o "$OUT/pairs_f16.txt" --precision float16
R --database "$OUT/mapping.h5" --queries "$OUT/query.h5" -o "$OUT/pairs_i8.txt" --precision int8
R --database "$OUT/mapping.h5" --queries "$OUT/query.h5" -o "$OUT/pairs_faiss.txt" \
  --faiss "PCA256,IVF64,SQ8" --nprobe 16
R --database "$OUT/mapping.h5" --queries "$OUT/query.h5" -o "$OUT/pairs_faiss_gps150.txt" \
  --faiss "PCA256,IVF64,SQ8" --nprobe 16 --gps-radius-m 150
R --database "$OUT/bow-mapping.h5" --queries "$OUT/bow-query.h5" -o "$OUT/bow.txt"
R --database "$OUT/bow-mapping.h5" --queries "$OUT/bow-query.h5" -o "$OUT/bow_nodensity.txt" --density-k 0
R --database "$OUT/bow-mapping.h5" --queries "$OUT/bow-query.h5" -o "$OUT/bow_gps150.txt" --gps-radius-m 150
echo
echo "== recall (correct: within 25 m and viewing directions within 60 deg) =="
for spec in "pairs.txt:DenseVLAD" "pairs_gps150.txt:DenseVLAD + GPS prior 150 m" \
  "pairs_gps75.txt:DenseVLAD + GPS prior 75 m" "pairs_f16.txt:DenseVLAD float16" \
  "pairs_i8.txt:DenseVLAD int8" "pairs_faiss.txt:DenseVLAD FAISS PCA256,IVF64,SQ8" \
  "pairs_faiss_gps150.txt:DenseVLAD FAISS + GPS prior 150 m" "bow.txt:BoW/HE (Disloc density)" \
  "bow_nodensity.txt:BoW/HE (no density)" "bow_gps150.txt:BoW/HE + GPS prior 150 m"; do
  "$BUILD/bench/retrieval/bench_retrieval_recall" "$DATASET" "$OUT/${spec%%:*}" "${spec#*:}"
done
echo
echo "== speed and memory (from the provenance sidecars) =="
/usr/bin/python3 - "$OUT" <<'PY'
import json, sys
out = sys.argv[1]
for f in ("mapping", "query", "bow-mapping", "bow-query"):
    p = json.load(open(f"{out}/{f}.h5.prov.json"))
    print(f"extract {f:12s} {p['counts']['images']:5d} images, {p['notes']['seconds_per_image']:.3f} s per image "
          f"per thread, {p['wall_seconds']:.1f} s wall, peak {p['peak_rss_bytes'] / 1e6:.0f} MB")
for f, what in (("pairs.txt", "exact float32"), ("pairs_f16.txt", "exact float16"),
                ("pairs_i8.txt", "exact int8"), ("pairs_faiss.txt", "FAISS"),
                ("bow.txt", "BoW inverted file")):
    r = json.load(open(f"{out}/{f}.prov.json"))
    c = r["counts"]
    mem = c.get("index_bytes", c["database_bytes"])
    print(f"retrieve {what:18s} {c['queries']} queries x {c['database_images']} images, "
          f"{r['notes']['ms_per_query']:.2f} ms per query, memory {mem / 1e6:.1f} MB"
          + (f" ({c['postings']} postings)" if "postings" in c else ""))
PY
