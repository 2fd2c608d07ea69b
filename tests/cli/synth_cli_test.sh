#!/usr/bin/env bash
# vloc-synth end to end: option errors, a killed run that leaves no complete-looking dataset
# and resumes, byte-identical output for the same seed (also when rendered in shards), and a
# dataset that vloc-dataset-info reads.
source "$(dirname "$0")/lib.sh"
SYNTH="$BIN/synth/vloc-synth"
INFO="$BIN/dataset_info/vloc-dataset-info"

# Usage errors: exit 2 with one line.
expect_exit 2 "$SYNTH" --scene moon -o "$WORK/x"
expect_contains "$ERR" "unknown --scene 'moon'" "unknown scene"
expect_exit 2 "$SYNTH" --size huge -o "$WORK/x"
expect_exit 2 "$SYNTH" --threads -3 -o "$WORK/x"
expect_exit 2 "$SYNTH" --shard 2/2 -o "$WORK/x"
expect_exit 2 "$SYNTH" --scene panoramas --queries 10 -o "$WORK/x"
expect_exit 2 "$SYNTH" --queries -1 -o "$WORK/x"
mkdir -p "$WORK/full" && touch "$WORK/full/keep.txt"
expect_exit 2 "$SYNTH" -o "$WORK/full"
expect_contains "$ERR" "exists and is not empty; pass --overwrite" "non-empty output"
expect_lines "$ERR" 1 "one-line error"
CHECKS=$((CHECKS + 1)); [[ -f "$WORK/full/keep.txt" ]] || fail "a refused run must not touch the folder"

# A killed run: no dataset under the final name, then a rerun resumes and completes.
"$SYNTH" --scene building --size tiny -o "$WORK/b" --threads 2 >"$WORK/kill.log" 2>&1 &
pid=$!
for _ in $(seq 1 100); do
  n=$(find "$WORK/b.partial" -name '*.jpg' 2>/dev/null | wc -l)
  [[ "$n" -ge 40 ]] && break
  sleep 0.1
done
kill -9 "$pid" 2>/dev/null; wait "$pid" 2>/dev/null
CHECKS=$((CHECKS + 1)); [[ ! -e "$WORK/b" ]] || fail "a killed run must not leave a dataset under the final name"
CHECKS=$((CHECKS + 1)); [[ -d "$WORK/b.partial" ]] || fail "a killed run keeps its partial folder"
# A write torn by the kill leaves a private temporary; plant one so the check is not timing-dependent.
mkdir -p "$WORK/b.partial/mapping/sensors/records_data/db"
echo torn >"$WORK/b.partial/mapping/sensors/records_data/db/.scan000_y000_p+00.jpg.tmp.99999.1"
expect_exit 0 "$SYNTH" --scene building --size tiny -o "$WORK/b" --threads 2
expect_contains "$ERR" "resuming:" "resume after kill"
CHECKS=$((CHECKS + 1)); [[ ! -e "$WORK/b.partial" ]] || fail "partial folder renamed at the end"
CHECKS=$((CHECKS + 1))
leftover=$(find "$WORK/b" -name '.*.tmp.*' | head -3)
[[ -z "$leftover" ]] || fail "temporaries of the killed run left in the dataset: $leftover"

# The same dataset from scratch, in two shards run one after the other: byte-identical.
expect_exit 0 "$SYNTH" --scene building --size tiny -o "$WORK/b2" --shard 0/2
expect_contains "$ERR" "waiting for the others" "first shard waits"
CHECKS=$((CHECKS + 1)); [[ ! -e "$WORK/b2" ]] || fail "an incomplete set of shards must not look complete"
expect_exit 0 "$SYNTH" --scene building --size tiny -o "$WORK/b2" --shard 1/2
checksums() { (cd "$1" && find . -type f ! -name '*.prov.json' -print0 | sort -z | xargs -0 md5sum); }
CHECKS=$((CHECKS + 1))
if ! diff <(checksums "$WORK/b") <(checksums "$WORK/b2") >"$WORK/diff.txt"; then
  fail "same seed must give byte-identical datasets: $(head -5 "$WORK/diff.txt")"
fi
n_files=$(checksums "$WORK/b" | wc -l)
CHECKS=$((CHECKS + 1)); [[ "$n_files" -gt 700 ]] || fail "expected > 700 files, got $n_files"

# The dataset reads as kapture: counts, depth, geotags, missing files.
expect_exit 0 "$INFO" "$WORK/b" --depth-stats --max-depth-maps 20
expect_contains "$OUT" "images: 360 (with pose 360, with GNSS 360, with depth 360)" "database counts"
expect_contains "$OUT" "images: 16 (with pose 0, with GNSS 16, with depth 0)" "query counts"
expect_contains "$OUT" "missing files: 0" "all files written"
expect_contains "$OUT" "valid pixels 100.0%" "indoor depth everywhere"

# Overwrite replaces the folder.
expect_exit 0 "$SYNTH" --scene building --size tiny -o "$WORK/full" --overwrite --seed 5
CHECKS=$((CHECKS + 1)); [[ ! -e "$WORK/full/keep.txt" && -f "$WORK/full/README.md" ]] || fail "--overwrite replaces"
finish
