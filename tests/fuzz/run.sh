#!/usr/bin/env bash
# Runs every fuzz target of a VLOC_FUZZ build for a bounded time from seeds made by
# vloc-fuzz-seeds, and prints one line per target: executions, new corpus entries, findings.
#   tests/fuzz/run.sh BUILD_FUZZ_DIR SECONDS_PER_TARGET [OUT_DIR]
# Exit 1 if any target found a crash, leak, timeout or non-vloc exception in vloc's code (the
# reproducer is kept in OUT_DIR/<target>/findings/, its log in OUT_DIR/<target>.log). A crash
# whose innermost frames are in libhdf5 (HDF5 1.10 has known overflows on corrupt files), or an
# allocation beyond the fuzzer's malloc limit made by libhdf5 itself (a corrupt file claiming a
# gigabyte-sized object), or the RSS limit reached with at least 90% of the live heap allocated
# by libhdf5, is reported as the library's and does not fail the run.
set -uo pipefail
BUILD="$1"; SECONDS_PER_TARGET="$2"; OUT="${3:-$BUILD/fuzz-out}"
BIN="$BUILD/tests/fuzz"
rm -rf "$OUT"; mkdir -p "$OUT/seeds"
"$BIN/vloc-fuzz-seeds" "$OUT/seeds" || { echo "cannot write the seeds"; exit 1; }
status=0
printf '%-16s %10s %8s %10s  %s\n' target executions exec/s corpus result
for t in text_artifacts kapture features_h5 preset; do
  mkdir -p "$OUT/$t/corpus" "$OUT/$t/findings"
  cp "$OUT/seeds/$t"/* "$OUT/$t/corpus/"
  TMPDIR="$OUT/$t" ASAN_OPTIONS=detect_leaks=1:allocator_may_return_null=1 \
    LSAN_OPTIONS=suppressions="$(dirname "$0")/lsan.supp":print_suppressions=0 \
    "$BIN/vloc-fuzz-$t" "$OUT/$t/corpus" -max_total_time="$SECONDS_PER_TARGET" -timeout=10 \
    -rss_limit_mb=2048 -max_len=65536 -print_final_stats=1 -artifact_prefix="$OUT/$t/findings/" \
    >"$OUT/$t.log" 2>&1
  rc=$?
  execs=$(awk '/stat::number_of_executed_units/ {print $NF}' "$OUT/$t.log")
  speed=$(awk '/stat::average_exec_per_sec/ {print $NF}' "$OUT/$t.log")
  corpus=$(ls "$OUT/$t/corpus" | wc -l)
  found=$(ls "$OUT/$t/findings" | wc -l)
  if [[ $rc == 0 && $found == 0 ]]; then result="no findings"
  elif awk '/ERROR: AddressSanitizer/ {on = 1} on && /^ *#[0-9]+ / {n++; if ($0 ~ /libhdf5/) lib = 1; if (n == 3) exit} END {exit !lib}' "$OUT/$t.log"; then
    # A crash inside HDF5 itself on a corrupt file (a bug of the library, reported, not ours).
    result="stopped by a crash inside libhdf5 on a corrupt file (library bug): $(ls "$OUT/$t/findings" | head -1) (log $OUT/$t.log)"
  elif awk '/ERROR: libFuzzer: out-of-memory \(malloc/ {on = 1} on && /^ *#[0-9]+ / {
              if (after) { lib = ($0 ~ /libhdf5/); exit }
              if ($0 ~ / in (malloc|calloc|realloc|operator new)/) after = 1 } END {exit !lib}' \
         "$OUT/$t.log"; then
    # libhdf5 asking for the gigabytes a corrupt file's header claims (the library's, not ours).
    result="stopped by an allocation of libhdf5 beyond the malloc limit on a corrupt file (library): $(ls "$OUT/$t/findings" | head -1) (log $OUT/$t.log)"
  elif awk '/ERROR: libFuzzer: out-of-memory \(used/ {on = 1}
            on && /^Live Heap Allocations/ {live = 1; next}
            live && !pct && /byte\(s\) \(/ {pct = $3; gsub(/[(%)]/, "", pct); next}
            live && pct && /^ *#[0-9]+ / {
              if (after) { lib = ($0 ~ /libhdf5/) && pct + 0 >= 90; exit }
              if ($0 ~ / in (malloc|calloc|realloc|operator new)/) after = 1 } END {exit !lib}' \
         "$OUT/$t.log"; then
    # Over the RSS limit with (nearly) all live memory allocated by libhdf5 itself: HDF5 1.10
    # looping over a corrupt file's structures (the library's, not ours).
    result="stopped by libhdf5 filling the memory limit on a corrupt file (library): $(ls "$OUT/$t/findings" | head -1) (log $OUT/$t.log)"
  else
    result="FOUND $found: $(ls "$OUT/$t/findings" | head -3 | tr '\n' ' ')(log $OUT/$t.log)"; status=1; fi
  printf '%-16s %10s %8s %10s  %s\n' "$t" "${execs:-?}" "${speed:-?}" "$corpus" "$result"
  rm -rf "$OUT/$t"/vloc-fuzz-*
done
exit $status
