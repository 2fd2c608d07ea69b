#!/usr/bin/env bash
# The bad-input and fault corpus (docs/RELIABILITY.md) on the tiny synthetic city: each case
# asserts the exit code, a one-line message naming the file, that no final-named output is
# left, and that a correct rerun then works and gives the bytes of an uninterrupted run.
#   faults: kill -9 and SIGTERM of extract, kill -9 of rerank and local-reconstruct at a random
#           point, a full disk (a small tmpfs; skipped with a message where it cannot be mounted)
#   lying files: truncated JPEG, inconsistent geo_origin.json, zero quaternion, number overflow
#   mistakes: unknown preset key, an output that is an input
#   provenance: command line recorded, identical bytes on identical reruns
source "$(dirname "$0")/lib.sh"
SRC="$(cd "$(dirname "$0")/../.." && pwd)"
EXTRACT="$BIN/extract/vloc-extract"
RERANK="$BIN/rerank/vloc-rerank"
LR="$BIN/local_reconstruct/vloc-local-reconstruct"
GEO="$BIN/geo_register/vloc-geo-register"
D="$WORK/data/city-tiny"
RUN="$WORK/out/city-tiny-tiny"
export TMPDIR="$WORK/tmp"  # COLMAP workspaces and anything else a stage might leave
mkdir -p "$TMPDIR"

# The reference run: every artifact of SR-SfM init. on the tiny city.
expect_exit 0 make --no-print-directory -C "$SRC" -f Makefile.eval NOBUILD=1 BUILD="$BUILD_DIR" \
  CONFIG=tiny DATA="$WORK/data" DATASET="$D" OUT="$WORK/out" PIPELINES=outdoor-sfm-init
CHECKS=$((CHECKS + 1)); [[ -s "$RUN/densevlad/lr-sfm-init.5dof.txt" ]] || fail "reference run incomplete"

# waits until FILE (a file or folder) holds at least N lines / entries, then kills PID with SIG.
kill_when() {  # kill_when SIG PID PATH N
  local sig="$1" pid="$2" path="$3" n="$4"
  for _ in $(seq 1 1000); do
    if [[ -d "$path" ]]; then (( $(ls "$path" | wc -l) >= n )) && break
    elif [[ -f "$path" ]]; then (( $(grep -c '' "$path") >= n )) && break; fi
    kill -0 "$pid" 2>/dev/null || break
    sleep 0.01
  done
  kill "-$sig" "$pid" 2>/dev/null
  wait "$pid" 2>/dev/null
  KILLED_RC=$?
}

# ---- extract: kill -9 and SIGTERM keep the sealed chunks; the rerun resumes to the same bytes.
XARGS=(--config "$SRC/configs/extract-sift/tiny.toml" --dataset "$D" --part mapping --threads 1)
expect_exit 0 "$EXTRACT" "${XARGS[@]}" --checkpoint-seconds 0 -o "$WORK/x/ref.h5"
CHECKS=$((CHECKS + 1)); cmp -s "$WORK/x/ref.h5" "$RUN/sift-mapping.h5" || fail "features depend on threads or checkpoints"
for sig in KILL TERM; do
  "$EXTRACT" "${XARGS[@]}" --checkpoint-seconds 0 -o "$WORK/x/$sig.h5" 2>"$WORK/x/$sig.err" &
  kill_when "$sig" $! "$WORK/x/$sig.h5.partial" $((20 + RANDOM % 200))
  CHECKS=$((CHECKS + 1)); [[ ! -e "$WORK/x/$sig.h5" ]] || fail "extract killed by $sig left a final output"
  if [[ "$sig" == TERM ]]; then
    CHECKS=$((CHECKS + 1)); [[ "$KILLED_RC" == 143 ]] || fail "SIGTERM: exit $KILLED_RC, expected 143"
    expect_contains "$(cat "$WORK/x/$sig.err")" "stopped: signal 15 after" "SIGTERM says what it kept"
  fi
  expect_exit 0 "$EXTRACT" "${XARGS[@]}" -o "$WORK/x/$sig.h5"
  expect_contains "$ERR" "resuming:" "extract resumes after $sig"
  CHECKS=$((CHECKS + 1)); cmp -s "$WORK/x/$sig.h5" "$WORK/x/ref.h5" || fail "extract resumed after $sig differs"
  CHECKS=$((CHECKS + 1)); [[ ! -e "$WORK/x/$sig.h5.partial" ]] || fail "partial left after the resumed run"
done
# Provenance: the command line is recorded, with the output checksum.
expect_contains "$(cat "$WORK/x/ref.h5.prov.json")" "\"--checkpoint-seconds\"" "command line in provenance"
expect_contains "$(cat "$WORK/x/ref.h5.prov.json")" "\"ref.h5\": \"xxh3-128:" "output checksum in provenance"

# ---- rerank and local-reconstruct: kill -9 at a random query, resume, same results.
RBASE=(--dataset "$D" --query-features "$RUN/sift-query.h5" --database-features "$RUN/sift-mapping.h5"
       --threads 1)
RARGS=("${RBASE[@]}" --config "$SRC/configs/rerank/tiny.toml" --pairs "$RUN/densevlad/shortlist.txt")
"$RERANK" "${RARGS[@]}" -o "$WORK/r/rerank.txt" 2>/dev/null &
kill_when KILL $! "$WORK/r/rerank.details.jsonl.partial" $((2 + RANDOM % 20))
CHECKS=$((CHECKS + 1)); [[ ! -e "$WORK/r/rerank.txt" && ! -e "$WORK/r/rerank.matches.h5" ]] || fail "killed rerank left outputs"
expect_exit 0 "$RERANK" "${RARGS[@]}" -o "$WORK/r/rerank.txt"
for f in rerank.txt rerank.sr.txt rerank.matches.h5; do
  CHECKS=$((CHECKS + 1)); cmp -s "$WORK/r/$f" "$RUN/densevlad/$f" || fail "resumed rerank: $f differs"
done
strip_seconds() { /usr/bin/python3 -c '
import json, sys
for line in open(sys.argv[1]):
    r = json.loads(line); r.pop("seconds", None); r.pop("workspace", None); print(json.dumps(r, sort_keys=True))' "$1"; }
LARGS=(--config "$SRC/configs/local-reconstruct/sfm-init.toml" --dataset "$D" --pairs "$RUN/densevlad/rerank.txt"
       --query-features "$RUN/sift-query.h5" --database-features "$RUN/sift-mapping.h5"
       --anchor-poses "$RUN/densevlad/rerank.sr.txt" --matches "$RUN/densevlad/rerank.matches.h5" --threads 1)
"$LR" "${LARGS[@]}" -o "$WORK/l/lr.jsonl" 2>/dev/null &
lr_pid=$!
for _ in $(seq 1 1000); do ls "$TMPDIR" | grep -q "^vloc-lr-" && break; sleep 0.01; done
sleep 0.$((RANDOM % 5))
kill -9 "$lr_pid" 2>/dev/null; wait "$lr_pid" 2>/dev/null
CHECKS=$((CHECKS + 1)); [[ ! -e "$WORK/l/lr.jsonl" ]] || fail "killed local-reconstruct left its output"
expect_exit 0 "$LR" "${LARGS[@]}" -o "$WORK/l/lr.jsonl"
CHECKS=$((CHECKS + 1)); [[ -z "$(ls "$TMPDIR" | grep '^vloc-lr-')" ]] || fail "workspaces of the killed run left: $(ls "$TMPDIR")"
CHECKS=$((CHECKS + 1)); [[ -z "$(ls "$TMPDIR" | grep -i 'colmap\|log\.')" ]] || fail "COLMAP/glog files left in TMPDIR: $(ls "$TMPDIR" | head -3)"
CHECKS=$((CHECKS + 1)); cmp -s <(strip_seconds "$WORK/l/lr.jsonl") <(strip_seconds "$RUN/densevlad/lr-sfm-init.jsonl") ||
  fail "resumed local-reconstruct differs from the uninterrupted run"

# ---- a full disk: one-line error, no crash, no final output; the rerun with space resumes.
DISK="$WORK/disk"; mkdir -p "$DISK"
if mount -t tmpfs -o size=3m tmpfs "$DISK" 2>/dev/null; then
  trap 'umount "$DISK" 2>/dev/null; rm -rf "$WORK"' EXIT
  full_disk() {  # full_disk NAME CMD... (the command writes under $DISK)
    local name="$1"; shift
    expect_exit 1 "$@"
    expect_lines "$ERR" 1 "$name on a full disk: one line"
    expect_contains "$ERR" "No space left on device" "$name names the full disk"
  }
  full_disk extract "$EXTRACT" "${XARGS[@]}" --checkpoint-seconds 0.5 -o "$DISK/f.h5" --log-level error
  CHECKS=$((CHECKS + 1)); [[ ! -e "$DISK/f.h5" ]] || fail "extract left a final output on a full disk"
  # Room for the features but not for merging the chunks into the output: refused up front.
  mount -o remount,size=120m "$DISK"
  full_disk "extract (merge)" "$EXTRACT" "${XARGS[@]}" -o "$DISK/f.h5" --log-level error
  expect_contains "$ERR" "for merging" "the merge's space is checked"
  CHECKS=$((CHECKS + 1)); [[ -z "$(ls -A "$DISK" | grep -v '^f.h5.partial$')" ]] || fail "files left beside the partial: $(ls -A "$DISK")"
  mount -o remount,size=250m "$DISK"
  expect_exit 0 "$EXTRACT" "${XARGS[@]}" -o "$DISK/f.h5"
  CHECKS=$((CHECKS + 1)); cmp -s "$DISK/f.h5" "$WORK/x/ref.h5" || fail "extract after a full disk differs"
  rm -rf "$DISK"/* "$DISK"/.[!.]*; mount -o remount,size=300k "$DISK"
  full_disk rerank "$RERANK" "${RARGS[@]}" -o "$DISK/rerank.txt" --log-level error
  CHECKS=$((CHECKS + 1)); [[ ! -e "$DISK/rerank.txt" && ! -e "$DISK/rerank.matches.h5" ]] || fail "rerank left outputs on a full disk"
  mount -o remount,size=20m "$DISK"
  expect_exit 0 "$RERANK" "${RARGS[@]}" -o "$DISK/rerank.txt"
  expect_contains "$ERR" "resuming:" "rerank resumes after a full disk"
  for f in rerank.txt rerank.sr.txt rerank.matches.h5; do
    CHECKS=$((CHECKS + 1)); cmp -s "$DISK/$f" "$RUN/densevlad/$f" || fail "rerank after a full disk: $f differs"
  done
  rm -rf "$DISK"/* "$DISK"/.[!.]*; mount -o remount,size=8k "$DISK"
  GARGS=(--config "$SRC/configs/geo-register/5dof.toml" --dataset "$D" --models "$RUN/densevlad/lr-sfm-init.jsonl"
         --fallback-poses "$RUN/densevlad/rerank.sr.txt")
  full_disk geo-register "$GEO" "${GARGS[@]}" -o "$DISK/poses.txt"
  CHECKS=$((CHECKS + 1)); [[ ! -e "$DISK/poses.txt" ]] || fail "geo-register left poses without their sidecar"
  mount -o remount,size=1m "$DISK"
  expect_exit 0 "$GEO" "${GARGS[@]}" -o "$DISK/poses.txt"
  CHECKS=$((CHECKS + 1)); cmp -s "$DISK/poses.txt" "$RUN/densevlad/lr-sfm-init.5dof.txt" || fail "geo-register after a full disk differs"
  rm -rf "$DISK"/* "$DISK"/.[!.]*; mount -o remount,size=200k "$DISK"
  full_disk evaluate "$BIN/evaluate/vloc-evaluate" --dataset "$D" -m "SR=$RUN/densevlad/rerank.sr.txt" \
    -o "$DISK/report" --log-level error
  CHECKS=$((CHECKS + 1)); [[ -z "$(ls -A "$DISK/report" 2>/dev/null)" ]] || fail "a half report was left: $(ls "$DISK/report")"
  umount "$DISK"
else
  echo "cannot mount a tmpfs here (not root?): full-disk cases skipped"
fi

# ---- files that lie.
cp -r "$D" "$WORK/bad"
Q="$WORK/bad/query/sensors/records_data/query"
head -c 9000 "$Q/q0005.jpg" >"$Q/q0005.trunc" && mv "$Q/q0005.trunc" "$Q/q0005.jpg"
expect_exit 1 "$EXTRACT" --config "$SRC/configs/extract-sift/tiny.toml" --dataset "$WORK/bad" --part query -o "$WORK/bad.h5" \
  --log-level error
expect_lines "$ERR" 1 "truncated JPEG: one line"
expect_contains "$ERR" "q0005.jpg: truncated image" "a truncated JPEG is refused, named"
CHECKS=$((CHECKS + 1)); [[ ! -e "$WORK/bad.h5" ]] || fail "output despite a truncated image"
cp -r "$D" "$WORK/geo"
sed -i 's/"utm_zone": 10,/"utm_zone": 10.5,/' "$WORK/geo/geo_origin.json"
expect_exit 1 "$GEO" --dataset "$WORK/geo" --models "$RUN/densevlad/lr-sfm-init.jsonl" -o "$WORK/g.txt"
expect_contains "$ERR" "utm_zone must be an integer" "fractional UTM zone refused"
sed -i 's/"utm_zone": 10.5,/"utm_zone": 10,/; s/"hemisphere": "N"/"hemisphere": "S"/' "$WORK/geo/geo_origin.json"
expect_exit 1 "$GEO" --dataset "$WORK/geo" --models "$RUN/densevlad/lr-sfm-init.jsonl" -o "$WORK/g.txt"
expect_contains "$ERR" "wrong zone or hemisphere" "flipped hemisphere refused"
expect_contains "$ERR" "geo_origin.json" "geo origin named"
/usr/bin/python3 - "$RUN/densevlad/lr-sfm-init.jsonl" "$WORK/zero-q.jsonl" <<'PY'
import json, sys
lines = open(sys.argv[1]).read().splitlines()
out = [lines[0]]
for line in lines[1:]:
    r = json.loads(line)
    if r.get("status") == "registered" and len(out) < 99:
        r["query"]["cam_from_frame"][:4] = [0, 0, 0, 0]
    out.append(json.dumps(r))
open(sys.argv[2], "w").write("\n".join(out) + "\n")
PY
expect_exit 1 "$GEO" --dataset "$D" --models "$WORK/zero-q.jsonl" -o "$WORK/g.txt"
expect_contains "$ERR" "zero-q.jsonl: record" "zero quaternion: file and record named"
CHECKS=$((CHECKS + 1)); [[ ! -e "$WORK/g.txt" ]] || fail "poses written from a zero quaternion"
printf '{"format": "vloc.geo_origin", "version": 1, "utm_zone": 1e999}\n' >"$WORK/geo/geo_origin.json"
expect_exit 1 "$GEO" --dataset "$WORK/geo" --models "$RUN/densevlad/lr-sfm-init.jsonl" -o "$WORK/g.txt"
expect_contains "$ERR" "geo_origin.json" "number overflow: the file is named"

# ---- mistakes: a typo in a preset, an output that is an input.
printf 'top-n = 5\nthreshold-pix = 3\n' >"$WORK/typo.toml"
expect_exit 2 "$RERANK" "${RBASE[@]}" --pairs "$RUN/densevlad/shortlist.txt" --config "$WORK/typo.toml" -o "$WORK/t/rerank.txt"
expect_contains "$ERR" "typo.toml: unknown key 'threshold-pix' (known keys:" "unknown preset key refused"
expect_contains "$ERR" "threshold-px" "known keys listed"
cp "$RUN/densevlad/shortlist.txt" "$WORK/in.txt"
expect_exit 2 "$RERANK" "${RBASE[@]}" --pairs "$WORK/in.txt" -o "$WORK/in.txt"
expect_contains "$ERR" "is also the input --pairs" "output = input refused"
CHECKS=$((CHECKS + 1)); cmp -s "$WORK/in.txt" "$RUN/densevlad/shortlist.txt" || fail "the input was touched"
expect_exit 2 "$GEO" --dataset "$D" --models "$RUN/densevlad/lr-sfm-init.jsonl" -o "$D/query/sensors/trajectories.txt"
expect_contains "$ERR" "would write into the dataset" "output into the dataset refused"
CHECKS=$((CHECKS + 1)); [[ ! -e "$D/query/sensors/trajectories.txt" ]] || fail "a file was written into the dataset"
finish
