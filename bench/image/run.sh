#!/usr/bin/env bash
# OpenImageIO's JPEG open race (docs/THREADS.md): runs bench_oiio_open_race RUNS times per mode
# on the ICC-profile JPEGs of tests/data/icc_jpegs and prints how many runs crashed and the read
# throughput of each mode.
#   bash bench/image/run.sh [BUILD=build] [RUNS=50] [THREADS=2] [ROUNDS=200]
set -uo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
build="${1:-$root/build}"
runs="${2:-50}"
threads="${3:-2}"
rounds="${4:-200}"
bin="$build/bench/image/bench_oiio_open_race"
images=("$root"/tests/data/icc_jpegs/*.jpg)
[[ -x $bin ]] || { echo "build first: $bin missing" >&2; exit 2; }
printf '%-10s %5s %8s %8s %10s\n' mode runs crashed failed images/s
for mode in unguarded locked-open guarded; do
  crashed=0 failed=0 rates=()
  for ((i = 0; i < runs; i++)); do
    out=$("$bin" "$mode" "$threads" "$rounds" "${images[@]}" 2>/dev/null)
    rc=$?
    if ((rc >= 128)); then
      crashed=$((crashed + 1))
    elif ((rc != 0)); then
      failed=$((failed + 1))
    else
      rates+=("$(awk '{print $NF}' <<<"$out")")
    fi
  done
  median=$(printf '%s\n' "${rates[@]:-0}" | sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}')
  printf '%-10s %5d %8d %8d %10s\n' "$mode" "$runs" "$crashed" "$failed" "$median"
done
echo "($threads threads x $rounds reads per run, ${#images[@]} images $(basename "${images[0]}")..., images/s = median over the runs that finished)"
