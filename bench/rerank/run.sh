#!/usr/bin/env bash
# Spatial re-ranking benchmark (thesis Sec. 3.4.1) on a benchmark run folder:
#   bench/rerank/run.sh [RUN] [DATASET] [QUERIES]
# defaults: RUN=out/city-small-default (made by `make -f Makefile.eval`), DATASET=data/city-small,
# QUERIES=40 (the first ones, --shard 0/...). For N = 50, 100, 200 candidates: seconds per
# query and pairs per second on this machine's cores, top-1 place recall before and after
# re-ranking, and NN / SR pose recall at the thesis thresholds.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
RUN="${1:-out/city-small-default}"
DATASET="${2:-data/city-small}"
QUERIES="${3:-40}"
BUILD="${BUILD:-$ROOT/build}"
TOTAL=$(/usr/bin/python3 -c "import sys; print(sum(1 for l in open('$RUN/densevlad/shortlist.txt') if not l.startswith('#')) // 100)" 2>/dev/null || echo 150)
SHARDS=$(( (TOTAL + QUERIES - 1) / QUERIES ))
OUT="$RUN/bench-rerank"
mkdir -p "$OUT"
echo "rerank benchmark: $QUERIES of $TOTAL queries ($(nproc) cores), $DATASET"
# A top-200 shortlist, so that N = 200 has 200 candidates.
"$BUILD/stages/retrieve/vloc-retrieve" --config "$ROOT/configs/retrieve/densevlad.toml" --top-k 200 \
  --database "$RUN/global-mapping.h5" --queries "$RUN/global-query.h5" -o "$OUT/shortlist-200.txt" 2>/dev/null
export VLOC_RECALL_LISTED_ONLY=1
first=1
for n in 50 100 200; do
  /usr/bin/time -f "%e s wall, %M KB peak" -o "$OUT/time-$n.txt" \
    "$BUILD/stages/rerank/vloc-rerank" --config "$ROOT/configs/rerank/default.toml" --top-n "$n" \
    --dataset "$DATASET" --pairs "$OUT/shortlist-200.txt" \
    --query-features "$RUN/sift-query.h5" --database-features "$RUN/sift-mapping.h5" \
    -o "$OUT/rerank-$n.txt" --shard "0/$SHARDS" --overwrite 2>"$OUT/log-$n.txt"
  f="$OUT/rerank-$n.shard-0-of-$SHARDS.txt"
  [[ "$SHARDS" == 1 ]] && f="$OUT/rerank-$n.txt"
  read -r wall _ <"$OUT/time-$n.txt"
  pairs=$(grep -vc '^#' "$f")
  q=$(cut -d' ' -f1 "$f" | grep -v '^#' | sort -u | wc -l)
  printf "N=%-4d %6.2f s/query  %6.1f pairs/s  %s\n" "$n" "$(echo "$wall / $q" | bc -l)" \
    "$(echo "$pairs / $wall" | bc -l)" "$(cat "$OUT/time-$n.txt")"
  if [[ "$first" == 1 ]]; then  # the same queries before re-ranking
    { echo "# vloc format: vloc.pairs 1"; grep -F -f <(cut -d' ' -f1 "$f" | grep -v '^#' | sort -u | sed 's/$/ /') \
        "$OUT/shortlist-200.txt"; } >"$OUT/shortlist-subset.txt"
    "$BUILD/bench/retrieval/bench_retrieval_recall" "$DATASET" "$OUT/shortlist-subset.txt" "retrieval order"
    first=0
  fi
  "$BUILD/bench/retrieval/bench_retrieval_recall" "$DATASET" "$f" "reranked top-$n"
done
