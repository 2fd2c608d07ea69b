#!/usr/bin/env bash
# vloc-retrieve itself as the database grows (docs/SCALE.md, "Memory at scale"): generated
# descriptors (bench_write_descriptors, the model of bench/retrieval/faiss_scale.cc) written as
# vloc global-descriptor files of N images, searched by exact float32 / float16 search and by
# FAISS PCA192,Flat (streamed into the index). Prints per size and method: the stage's peak
# memory and wall time, the search's ms per query, the memory held for the database, bytes per
# database image, and recall@100 of the planted place.
#
#   bench/retrieval/retrieve_memory.sh [OUT=out/bench-retrieve-memory] [N...=10000 100000 300000]
#
# Disk: 17.8 KB per database image at 4096 dims (5.3 GB at 3*10^5). Generated files are reused.
set -euo pipefail
OUT="${1:-out/bench-retrieve-memory}"
shift || true
if [[ $# -gt 0 ]]; then SIZES=("$@"); else SIZES=(10000 100000 300000); fi
BUILD="${BUILD:-build}"
D="${D:-4096}"; M="${M:-300}"
RETRIEVE="$BUILD/stages/retrieve/vloc-retrieve"
WRITE="$BUILD/bench/retrieval/bench_write_descriptors"
OPENBLAS=/usr/lib/x86_64-linux-gnu/openblas-pthread
[[ -f "$OPENBLAS/libblas.so.3" ]] && export LD_LIBRARY_PATH="$OPENBLAS${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
mkdir -p "$OUT"
printf '%-9s %-22s %8s %8s %9s %11s %9s %7s\n' images method "peak MB" "wall s" "ms/query" "database MB" "B/image" "R@100"
for n in "${SIZES[@]}"; do
  G="$OUT/gen-$n"
  if [[ ! -f "$G/truth.txt" ]]; then
    "$WRITE" "$n" "$D" "$M" "$G.partial" 2>/dev/null
    rm -rf "$G"; mv "$G.partial" "$G"
  fi
  for method in exact-float32 exact-float16 faiss-PCA192,Flat; do
    case "$method" in
      exact-*) flags=(--precision "${method#exact-}") ;;
      faiss-*) flags=(--faiss "${method#faiss-}") ;;
    esac
    out="$G/$method.txt"
    /usr/bin/time -f "%e %M" -o "$G/$method.time" "$RETRIEVE" --database "$G/mapping.h5" \
      --queries "$G/query.h5" -o "$out" --top-k 100 "${flags[@]}" --log-level warning
    read -r wall kb <"$G/$method.time"
    /usr/bin/python3 - "$n" "$method" "$out" "$G/truth.txt" "$wall" "$kb" <<'PY'
import json, sys
n, method, out, truth, wall, kb = sys.argv[1:]
want = dict(l.split() for l in open(truth))
got = {}
for line in open(out):
    if line.startswith("#"):
        continue
    q, d, _ = line.split()
    got.setdefault(q, set()).add(d)
hits = sum(want[q] in got.get(q, ()) for q in want)
p = json.load(open(out + ".prov.json"))
db = p["counts"]["database_bytes"]
print("%-9s %-22s %8.0f %8.1f %9.2f %11.1f %9.0f %6.1f%%" % (
    n, method, int(kb) / 1024, float(wall), p["notes"]["ms_per_query"], db / 1e6, db / int(n),
    100.0 * hits / len(want)))
PY
  done
done
