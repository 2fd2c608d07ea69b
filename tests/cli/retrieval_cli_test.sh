#!/usr/bin/env bash
# vloc-train, vloc-extract, vloc-retrieve end to end on the tiny synthetic city: recall well
# above chance, sharded shortlists equal the unsharded one, the GPS prior filters, resume,
# and clear errors for bad input.
source "$(dirname "$0")/lib.sh"
SYNTH="$BIN/synth/vloc-synth"
TRAIN="$BIN/train/vloc-train"
EXTRACT="$BIN/extract/vloc-extract"
RETRIEVE="$BIN/retrieve/vloc-retrieve"
RECALL="$BUILD_DIR/bench/retrieval/bench_retrieval_recall"
D="$WORK/city"
expect_exit 0 "$SYNTH" --scene city --size tiny -o "$D"

# A small model (fast): 32 words, PCA to 128 dims.
expect_exit 0 "$TRAIN" --dataset "$D" -o "$WORK/model.h5" --clusters 32 --codebook-images 40 \
  --descriptors-per-image 200 --pca-dims 128 --pca-images 200 --stride 8
expect_contains "$(cat "$WORK/model.h5.prov.json")" '"dims": 128' "model dimensions in provenance"
for part in mapping query; do
  expect_exit 0 "$EXTRACT" --dataset "$D" --part $part --feature densevlad --model "$WORK/model.h5" -o "$WORK/$part.h5"
done
expect_exit 0 "$RETRIEVE" --database "$WORK/mapping.h5" --queries "$WORK/query.h5" -o "$WORK/pairs.txt" --top-k 20
CHECKS=$((CHECKS + 1))
n=$(grep -vc '^#' "$WORK/pairs.txt"); [[ "$n" == 480 ]] || fail "24 queries x 20 = 480 pairs, got $n"
expect_exit 0 "$RECALL" "$D" "$WORK/pairs.txt"
r10=$(echo "$OUT" | sed -E 's/.*R@10 +([0-9.]+)%.*/\1/')
CHECKS=$((CHECKS + 1)); awk "BEGIN{exit !($r10 >= 60)}" || fail "DenseVLAD recall@10 $r10% is too low: $OUT"

# PCA whitening trained on another city's images (--pca-dataset): named in the provenance,
# and retrieval still well above chance; a missing PCA dataset is a usage error.
expect_exit 0 "$SYNTH" --scene city --size tiny --seed 2 -o "$WORK/city2"
expect_exit 0 "$TRAIN" --dataset "$D" -o "$WORK/model-pca2.h5" --clusters 32 --codebook-images 40 \
  --descriptors-per-image 200 --pca-dims 128 --pca-images 200 --stride 8 --pca-dataset "$WORK/city2"
expect_contains "$(cat "$WORK/model-pca2.h5.prov.json")" "\"pca_dataset\": \"$WORK/city2\"" "PCA dataset in provenance"
# Several pooled (the way to 4096 dimensions: more training images than one city has).
expect_exit 0 "$TRAIN" --dataset "$D" -o "$WORK/model-pool.h5" --clusters 32 --codebook-images 40 \
  --descriptors-per-image 200 --pca-dims 16 --pca-images 60 --stride 8 --pca-dataset "$WORK/city2" \
  --pca-dataset "$D"
expect_contains "$(cat "$WORK/model-pool.h5.prov.json")" "\"pca_dataset\": \"$WORK/city2,$D\"" "pooled PCA datasets"
expect_contains "$(cat "$WORK/model-pool.h5.prov.json")" "\"pca_pool_images\": 1104" "both cities' 552 images pooled"
for part in mapping query; do
  expect_exit 0 "$EXTRACT" --dataset "$D" --part $part --feature densevlad --model "$WORK/model-pca2.h5" -o "$WORK/pca2-$part.h5"
done
expect_exit 0 "$RETRIEVE" --database "$WORK/pca2-mapping.h5" --queries "$WORK/pca2-query.h5" -o "$WORK/pca2-pairs.txt" --top-k 20
expect_exit 0 "$RECALL" "$D" "$WORK/pca2-pairs.txt"
r10=$(echo "$OUT" | sed -E 's/.*R@10 +([0-9.]+)%.*/\1/')
CHECKS=$((CHECKS + 1)); awk "BEGIN{exit !($r10 >= 50)}" || fail "recall@10 with another city's PCA $r10%: $OUT"
expect_exit 2 "$TRAIN" --dataset "$D" -o "$WORK/x.h5" --pca-dataset "$WORK/nowhere"
expect_contains "$ERR" "nowhere" "missing PCA dataset named"

# Shards over queries concatenate to the unsharded shortlist, byte for byte.
for k in 0 1 2; do
  expect_exit 0 "$RETRIEVE" --database "$WORK/mapping.h5" --queries "$WORK/query.h5" -o "$WORK/pairs.txt" \
    --top-k 20 --shard $k/3
done
MERGE="$BIN/merge/vloc-merge"
cp "$WORK/pairs.txt" "$WORK/pairs.unsharded.txt"
expect_exit 0 "$MERGE" -o "$WORK/pairs.txt" --shards 3
CHECKS=$((CHECKS + 1))
cmp -s "$WORK/pairs.txt" "$WORK/pairs.unsharded.txt" || fail "merged shortlists differ from the unsharded one"

# Sharded extraction merges to the same descriptors: retrieval with the merged database file
# gives the identical shortlist.
for k in 0 1; do
  expect_exit 0 "$EXTRACT" --dataset "$D" --part mapping --feature densevlad --model "$WORK/model.h5" \
    -o "$WORK/db2.h5" --shard $k/2
done
expect_exit 1 "$MERGE" -o "$WORK/db2.h5" --shards 3
expect_contains "$ERR" "shard 0/3 is missing" "missing shard named"
expect_exit 0 "$MERGE" -o "$WORK/db2.h5" --shards 2 --remove-shards
expect_exit 0 "$RETRIEVE" --database "$WORK/db2.h5" --queries "$WORK/query.h5" -o "$WORK/pairs2.txt" --top-k 20
CHECKS=$((CHECKS + 1))
cmp -s "$WORK/pairs2.txt" "$WORK/pairs.unsharded.txt" || fail "merged sharded extraction differs from the unsharded one"
CHECKS=$((CHECKS + 1)); [[ ! -e "$WORK/db2.shard-0-of-2.h5" ]] || fail "--remove-shards removes the shards"
# Overlapping shards are refused.
cp "$WORK/query.h5" "$WORK/dup.shard-0-of-2.h5"; cp "$WORK/query.h5" "$WORK/dup.shard-1-of-2.h5"
expect_exit 1 "$MERGE" -o "$WORK/dup.h5" --shards 2
expect_contains "$ERR" "no provenance sidecar" "shards without sidecars are not merged unchecked"
expect_exit 1 "$MERGE" -o "$WORK/dup.h5" --shards 2 --unchecked
expect_contains "$ERR" "shards overlap" "overlap detected"
# Shards are checked against their sidecars: a copy of another shard (sidecar and all), a
# truncated shard and a torn last line are refused, and nothing is written.
for k in 0 1; do
  expect_exit 0 "$RETRIEVE" --database "$WORK/mapping.h5" --queries "$WORK/query.h5" -o "$WORK/chk.txt" --top-k 20 --shard $k/2
done
cp "$WORK/chk.shard-0-of-2.txt" "$WORK/keep.txt"; cp "$WORK/chk.shard-1-of-2.txt" "$WORK/keep1.txt"
cp "$WORK/chk.shard-1-of-2.txt.prov.json" "$WORK/keep1.prov.json"
cp "$WORK/chk.shard-0-of-2.txt" "$WORK/chk.shard-1-of-2.txt"; cp "$WORK/chk.shard-0-of-2.txt.prov.json" "$WORK/chk.shard-1-of-2.txt.prov.json"
expect_exit 1 "$MERGE" -o "$WORK/chk.txt" --shards 2
expect_contains "$ERR" "made as shard 0/2" "a copy of shard 0 posing as shard 1"
cp "$WORK/keep1.txt" "$WORK/chk.shard-1-of-2.txt"; cp "$WORK/keep1.prov.json" "$WORK/chk.shard-1-of-2.txt.prov.json"
head -c 1000 "$WORK/keep.txt" >"$WORK/chk.shard-0-of-2.txt"
expect_exit 1 "$MERGE" -o "$WORK/chk.txt" --shards 2
expect_contains "$ERR" "checksum differs" "a torn shard"
expect_lines "$ERR" 1 "torn shard: one line"
CHECKS=$((CHECKS + 1)); [[ ! -e "$WORK/chk.txt" ]] || fail "a refused merge wrote its output"
cp "$WORK/keep.txt" "$WORK/chk.shard-0-of-2.txt"
expect_exit 0 "$MERGE" -o "$WORK/chk.txt" --shards 2

# hloc's parse_retrieval (hloc/utils/parsers.py, both its `split()` and older `split(' ')`
# versions) reads the hloc style and refuses vloc's stamped one; kapture pairsfiles are read.
expect_exit 0 "$RETRIEVE" --database "$WORK/mapping.h5" --queries "$WORK/query.h5" -o "$WORK/hloc.txt" --top-k 20 --pairs-format hloc
expect_exit 0 /usr/bin/python3 - "$WORK/hloc.txt" <<'PY'
import sys
from collections import defaultdict
retrieval = defaultdict(list)
with open(sys.argv[1]) as f:
    for p in f.read().rstrip('\n').split('\n'):
        q, r = p.split(' ')
        retrieval[q].append(r)
assert len(retrieval) == 24 and all(len(v) == 20 for v in retrieval.values()), len(retrieval)
PY
awk '!/^#/ {print $1 ", " $2 ", " $3}' "$WORK/pairs.unsharded.txt" | { echo "# kapture format: 1.1"; cat; } >"$WORK/kapture-pairs.txt"
expect_exit 0 "$RECALL" "$D" "$WORK/pairs.unsharded.txt"; vloc_recall="${OUT#* }"
expect_exit 0 "$RECALL" "$D" "$WORK/kapture-pairs.txt"
CHECKS=$((CHECKS + 1)); [[ "${OUT#* }" == "$vloc_recall" ]] || fail "kapture pairsfile read differently: $OUT vs $vloc_recall"

# GPS prior: every candidate lies within the radius of the query's prior (checked by recall
# tool indirectly: a 1 m radius leaves (almost) nobody a candidate).
expect_exit 0 "$RETRIEVE" --database "$WORK/mapping.h5" --queries "$WORK/query.h5" -o "$WORK/gps.txt" \
  --gps-radius-m 1 --dataset "$D"
expect_contains "$ERR" "empty shortlist" "a tiny radius empties shortlists, recorded"
expect_exit 2 "$RETRIEVE" --database "$WORK/mapping.h5" --queries "$WORK/query.h5" -o "$WORK/x.txt" --gps-radius-m 50

# A compact database (float16 / int8 in memory): the same first candidates, less memory.
for p in float32 float16 int8; do
  expect_exit 0 "$RETRIEVE" --database "$WORK/mapping.h5" --queries "$WORK/query.h5" -o "$WORK/$p.txt" \
    --top-k 20 --precision $p
  same=$(paste -d' ' <(awk '!/^#/ && !seen[$1]++ {print $1, $2}' "$WORK/$p.txt") \
    <(awk '!/^#/ && !seen[$1]++ {print $1, $2}' "$WORK/pairs.unsharded.txt") | awk '$2 == $4' | wc -l)
  CHECKS=$((CHECKS + 1)); [[ "$same" -ge 22 ]] || fail "$p: top-1 equals float32 for only $same of 24 queries"
done
f32=$(grep -o '"database_bytes": [0-9]*' "$WORK/float32.txt.prov.json" | grep -o '[0-9]*$')
i8=$(grep -o '"database_bytes": [0-9]*' "$WORK/int8.txt.prov.json" | grep -o '[0-9]*$')
CHECKS=$((CHECKS + 1)); [[ $((i8 * 3)) -lt "$f32" ]] || fail "int8 database $i8 bytes vs float32 $f32"
expect_exit 2 "$RETRIEVE" --database "$WORK/mapping.h5" --queries "$WORK/query.h5" -o "$WORK/x.txt" --precision int4
expect_exit 2 "$RETRIEVE" --database "$WORK/mapping.h5" --queries "$WORK/query.h5" -o "$WORK/x.txt" \
  --precision int8 --faiss IVF4,Flat

# FAISS honours the GPS prior too (the selector is applied while scanning).
expect_exit 0 "$RETRIEVE" --database "$WORK/mapping.h5" --queries "$WORK/query.h5" -o "$WORK/faiss_gps.txt" \
  --faiss "IVF4,Flat" --nprobe 4 --gps-radius-m 1 --dataset "$D"
expect_contains "$ERR" "empty shortlist" "FAISS with a tiny radius empties shortlists"
expect_exit 0 "$RETRIEVE" --database "$WORK/mapping.h5" --queries "$WORK/query.h5" -o "$WORK/faiss_all.txt" \
  --faiss "IVF4,Flat" --nprobe 4 --top-k 20
CHECKS=$((CHECKS + 1))
cmp -s <(cut -d' ' -f1,2 "$WORK/faiss_all.txt") <(cut -d' ' -f1,2 "$WORK/pairs.unsharded.txt") ||
  fail "IVF,Flat visiting every list must equal exact search"
# Further FAISS settings by name: nprobe given that way equals --nprobe; a setting the index
# has no use for is refused with its name, not ignored; the option alone is a usage error.
expect_exit 0 "$RETRIEVE" --database "$WORK/mapping.h5" --queries "$WORK/query.h5" -o "$WORK/faiss_params.txt" \
  --faiss "IVF4,Flat" --nprobe 1 --faiss-params nprobe=4 --top-k 20
CHECKS=$((CHECKS + 1))
cmp -s <(cut -d' ' -f1,2 "$WORK/faiss_params.txt") <(cut -d' ' -f1,2 "$WORK/pairs.unsharded.txt") ||
  fail "--faiss-params nprobe=4 must equal --nprobe 4"
expect_exit 1 "$RETRIEVE" --database "$WORK/mapping.h5" --queries "$WORK/query.h5" -o "$WORK/x.txt" \
  --faiss "IVF4,Flat" --faiss-params efSearch=64
expect_contains "$ERR" "efSearch" "an unusable FAISS setting is named"
CHECKS=$((CHECKS + 1)); [[ ! -e "$WORK/x.txt" ]] || fail "no pairs file after a refused setting"
expect_exit 2 "$RETRIEVE" --database "$WORK/mapping.h5" --queries "$WORK/query.h5" -o "$WORK/x.txt" \
  --faiss-params nprobe=4
# The database is streamed into the index: trained on a spread sample of 8 descriptors, IVF,Flat
# visiting every list is still exact search; the sample size is recorded.
expect_exit 0 "$RETRIEVE" --database "$WORK/mapping.h5" --queries "$WORK/query.h5" -o "$WORK/faiss_sample.txt" \
  --faiss "IVF4,Flat" --nprobe 4 --top-k 20 --faiss-train-rows 8
CHECKS=$((CHECKS + 1))
cmp -s <(cut -d' ' -f1,2 "$WORK/faiss_sample.txt") <(cut -d' ' -f1,2 "$WORK/pairs.unsharded.txt") ||
  fail "IVF,Flat trained on a sample must still equal exact search"
expect_contains "$(cat "$WORK/faiss_sample.txt.prov.json")" '"training_rows": 8' "training sample recorded"
expect_exit 2 "$RETRIEVE" --database "$WORK/mapping.h5" --queries "$WORK/query.h5" -o "$WORK/x.txt" \
  --faiss "IVF4,Flat" --faiss-train-rows 0

# BoW with Hamming embedding: a small vocabulary, inverted-file retrieval, recall above chance,
# shards equal to the unsharded shortlist, the GPS prior, and mixed inputs refused.
expect_exit 0 "$TRAIN" --dataset "$D" --type bow -o "$WORK/bow.h5" --words 256 --codebook-images 60 \
  --descriptors-per-image 300 --max-keypoints 1000 --kmeans-iterations 8
expect_contains "$(cat "$WORK/bow.h5.prov.json")" '"words": 256' "vocabulary size in provenance"
for part in mapping query; do
  expect_exit 0 "$EXTRACT" --dataset "$D" --part $part --feature bow --model "$WORK/bow.h5" -o "$WORK/bow-$part.h5"
done
expect_exit 0 "$RETRIEVE" --database "$WORK/bow-mapping.h5" --queries "$WORK/bow-query.h5" -o "$WORK/bow.txt" --top-k 20
expect_contains "$(cat "$WORK/bow.txt.prov.json")" '"postings"' "inverted-file size recorded"
expect_exit 0 "$RECALL" "$D" "$WORK/bow.txt"
r10=$(echo "$OUT" | sed -E 's/.*R@10 +([0-9.]+)%.*/\1/')
CHECKS=$((CHECKS + 1)); awk "BEGIN{exit !($r10 >= 50)}" || fail "BoW/HE recall@10 $r10% is too low: $OUT"
for k in 0 1; do
  expect_exit 0 "$RETRIEVE" --database "$WORK/bow-mapping.h5" --queries "$WORK/bow-query.h5" -o "$WORK/bows.txt" \
    --top-k 20 --shard $k/2
done
expect_exit 0 "$MERGE" -o "$WORK/bows.txt" --shards 2
CHECKS=$((CHECKS + 1)); cmp -s "$WORK/bows.txt" "$WORK/bow.txt" || fail "sharded BoW shortlists differ"
for k in 0 1; do
  expect_exit 0 "$EXTRACT" --dataset "$D" --part mapping --feature bow --model "$WORK/bow.h5" -o "$WORK/bowdb.h5" --shard $k/2
done
expect_exit 0 "$MERGE" -o "$WORK/bowdb.h5" --shards 2
expect_exit 0 "$RETRIEVE" --database "$WORK/bowdb.h5" --queries "$WORK/bow-query.h5" -o "$WORK/bow2.txt" --top-k 20
CHECKS=$((CHECKS + 1)); cmp -s "$WORK/bow2.txt" "$WORK/bow.txt" || fail "merged sharded BoW extraction differs"
expect_exit 0 "$RETRIEVE" --database "$WORK/bow-mapping.h5" --queries "$WORK/bow-query.h5" -o "$WORK/bowgps.txt" \
  --gps-radius-m 1 --dataset "$D"
expect_contains "$ERR" "empty shortlist" "BoW with a tiny radius empties shortlists"
expect_exit 1 "$RETRIEVE" --database "$WORK/bow-mapping.h5" --queries "$WORK/query.h5" -o "$WORK/mix.txt"
expect_contains "$ERR" "different kinds of features" "BoW database with DenseVLAD queries"
expect_exit 2 "$RETRIEVE" --database "$WORK/bow-mapping.h5" --queries "$WORK/bow-query.h5" -o "$WORK/mix.txt" --faiss IVF4,Flat
expect_exit 1 "$EXTRACT" --dataset "$D" --feature bow --model "$WORK/model.h5" -o "$WORK/bad.h5"
expect_contains "$ERR" "expected 'vloc.bow_model'" "a DenseVLAD model is not a BoW model"

# Learned global descriptors: a tiny ONNX network built here (no weights are downloadable).
expect_exit 0 /usr/bin/python3 "$(dirname "$0")/../support/make_tiny_onnx.py" "$WORK/tiny.onnx"
for part in mapping query; do
  expect_exit 0 "$EXTRACT" --dataset "$D" --part $part --feature learned --model "$WORK/tiny.onnx" \
    --dnn-size 64x48 -o "$WORK/net-$part.h5"
done
expect_exit 0 "$RETRIEVE" --database "$WORK/net-mapping.h5" --queries "$WORK/net-query.h5" -o "$WORK/net.txt" --top-k 5
CHECKS=$((CHECKS + 1))
n=$(grep -vc '^#' "$WORK/net.txt"); [[ "$n" == 120 ]] || fail "24 queries x 5 = 120 learned pairs, got $n"
echo "garbage" >"$WORK/bad.onnx"
expect_exit 1 "$EXTRACT" --dataset "$D" --part query --feature learned --model "$WORK/bad.onnx" -o "$WORK/bad.h5"
expect_lines "$ERR" 1 "corrupt network"
expect_contains "$ERR" "OpenCV DNN cannot read this model" "corrupt network message"
expect_exit 2 "$EXTRACT" --dataset "$D" --part query --feature learned --model "$WORK/tiny.onnx" --dnn-size 64 -o "$WORK/bad.h5"

# Resume: a second run skips everything; SIFT local features too.
expect_exit 0 "$EXTRACT" --dataset "$D" --part query --feature densevlad --model "$WORK/model.h5" -o "$WORK/query.h5"
expect_contains "$ERR" "resuming: 24 of 24 images already done" "resume"
expect_exit 0 "$EXTRACT" --dataset "$D" --part query --feature sift --max-keypoints 500 -o "$WORK/sift.h5" --shard 1/4
CHECKS=$((CHECKS + 1)); [[ -f "$WORK/sift.shard-1-of-4.h5" ]] || fail "sharded SIFT output"

# Bad input: one line, right exit code, no output left behind.
expect_exit 2 "$EXTRACT" --dataset "$D" --feature densevlad -o "$WORK/y.h5"
expect_contains "$ERR" "needs --model" "densevlad without a model"
echo "not hdf5" >"$WORK/bad_model.h5"
expect_exit 1 "$EXTRACT" --dataset "$D" --feature densevlad --model "$WORK/bad_model.h5" -o "$WORK/y.h5"
expect_lines "$ERR" 1 "corrupt model"
expect_contains "$ERR" "not a readable HDF5 file" "corrupt model message"
cp "$D/query/sensors/records_data/query/q0003.jpg" "$WORK/q0003.bak"
head -c 300 "$WORK/q0003.bak" >"$D/query/sensors/records_data/query/q0003.jpg"
expect_exit 1 "$EXTRACT" --dataset "$D" --part query --feature sift -o "$WORK/broken.h5"
expect_contains "$ERR" "query/q0003.jpg" "the broken image is named"
CHECKS=$((CHECKS + 1)); [[ ! -e "$WORK/broken.h5" ]] || fail "a failed extraction must not leave a complete-looking output"
expect_exit 0 "$EXTRACT" --dataset "$D" --part query --feature sift -o "$WORK/broken.h5" --skip-unreadable
expect_contains "$(cat "$WORK/broken.h5.prov.json")" '"failed": 1' "skipped image recorded"
finish
