#!/usr/bin/env bash
# The benchmark through Makefile.eval on the tiny synthetic city (CONFIG=tiny): the table and
# report appear; a second make does nothing; a newer input reruns only its stage and what
# follows; `make rerank` reruns one stage; SHARDS=3 -j3 equals the unsharded run byte for byte;
# a killed rerank leaves no output and resumes; bad input to rerank/evaluate gives one-line
# errors or recorded outcomes; the HTML report renders in headless Chromium.
source "$(dirname "$0")/lib.sh"
SRC="$(cd "$(dirname "$0")/../.." && pwd)"
RERANK="$BIN/rerank/vloc-rerank"
EVALUATE="$BIN/evaluate/vloc-evaluate"
MK=(make --no-print-directory -C "$SRC" -f Makefile.eval NOBUILD=1 BUILD="$BUILD_DIR" CONFIG=tiny
    DATA="$WORK/data" DATASET="$WORK/data/city-tiny" OUT="$WORK/out")
RUN="$WORK/out/city-tiny-tiny"

# The whole benchmark: dataset generated on the way, table printed at the end.
expect_exit 0 "${MK[@]}"
expect_contains "$OUT" "5 m, 5°" "comparison table printed"
expect_contains "$OUT" "report.html" "report named"
for f in evaluation.json table.md table.txt errors.csv report.md report.html cdf_position.png \
         cdf_orientation.png; do
  CHECKS=$((CHECKS + 1)); [[ -s "$RUN/report/$f" ]] || fail "report/$f missing"
done
expect_contains "$(cat "$RUN/report/table.md")" "| SR |" "SR row"
expect_contains "$(cat "$RUN/report/report.html")" "data:image/png;base64," "plots inlined"
# NN/SR recall at the loosest threshold is well above chance on the tiny city.
sr30=$(awk '$1 == "SR" {print $7}' "$RUN/report/table.txt")
CHECKS=$((CHECKS + 1)); awk "BEGIN{exit !($sr30 >= 30)}" || fail "SR recall at 30 m, 20° is $sr30%"

# Local reconstruction: SfM-init registers some queries within centimetres; SfM from scratch
# fails on the tiny city's short baselines, falls back to SR and says so.
best=$(awk -F, '$1 == "SR-SfM-init" && $3 == 1 {print $4}' "$RUN/report/errors.csv" | sort -g | head -1)
CHECKS=$((CHECKS + 1)); awk "BEGIN{exit !(${best:-99} < 0.1)}" || fail "best SfM-init position error ${best:-?} m"
CHECKS=$((CHECKS + 1)); grep -q '"source":"fallback_SR"' "$RUN/densevlad/lr-sfm.5dof.details.jsonl" || fail "fallback not recorded"
CHECKS=$((CHECKS + 1)); grep -q '"reason":"' "$RUN/densevlad/lr-sfm.5dof.details.jsonl" || fail "fallback reason not recorded"
# The reprojection error (thesis Tab. 3.3) against the dataset's reference points: exact at the
# reference poses, a few pixels for SfM-init's best query; a malformed points file is a one-line
# error naming it.
expect_contains "$(cat "$RUN/report/report.md")" "reproj 50% px" "reprojection quantiles reported"
expect_exit 0 "$EVALUATE" --dataset "$WORK/data/city-tiny" -o "$WORK/eval-gt" \
  -m "GT=$WORK/data/city-tiny/ground_truth/query_poses.txt"
worst=$(awk -F, 'NR > 1 {print $7}' "$WORK/eval-gt/errors.csv" | sort -g | tail -1)
CHECKS=$((CHECKS + 1)); awk "BEGIN{exit !(${worst:-99} < 1e-6)}" || fail "reprojection at the reference poses ${worst:-?} px"
best=$(awk -F, '$1 == "SR-SfM-init" && $3 == 1 {print $7}' "$RUN/report/errors.csv" | sort -g | head -1)
CHECKS=$((CHECKS + 1)); awk "BEGIN{exit !(${best:-99} < 2)}" || fail "best SfM-init reprojection error ${best:-?} px"
printf '# vloc format: vloc.reference_points 1\nquery/q0000.jpg 1 2 3\n' >"$WORK/bad-points.txt"
expect_exit 1 "$EVALUATE" --dataset "$WORK/data/city-tiny" -o "$WORK/eval-bad" \
  -m "GT=$WORK/data/city-tiny/ground_truth/query_poses.txt" --reference-points "$WORK/bad-points.txt"
expect_lines "$ERR" 1 "bad reference points: one line"
expect_contains "$ERR" "bad-points.txt" "bad reference points named"
# The run's geo origin is written into the run folder and every stage reads it from there.
CHECKS=$((CHECKS + 1)); cmp -s "$RUN/geo_origin.json" "$WORK/data/city-tiny/geo_origin.json" || fail "run geo origin differs from the dataset's"
CHECKS=$((CHECKS + 1)); grep -q "$RUN/geo_origin.json" "$RUN/densevlad/rerank.txt.prov.json" 2>/dev/null || grep -rq "$RUN/geo_origin.json" "$RUN/densevlad/" || fail "stages do not read the run's geo origin"
LR="$BIN/local_reconstruct/vloc-local-reconstruct"
LR_ARGS=(--dataset "$WORK/data/city-tiny" --pairs "$RUN/densevlad/rerank.txt"
         --query-features "$RUN/sift-query.h5" --database-features "$RUN/sift-mapping.h5"
         --anchor-poses "$RUN/densevlad/rerank.sr.txt")
expect_exit 1 "$LR" "${LR_ARGS[@]}" -o "$WORK/lr/x.jsonl" --colmap /nonexistent/colmap
expect_lines "$ERR" 1 "missing COLMAP: one line"
expect_contains "$ERR" "COLMAP not found" "missing COLMAP named"
# The 3D-structure baseline's binaries: a database without poses and a corrupt global model are
# one-line errors, and nothing is written.
TRI="$BIN/triangulate/vloc-triangulate"
mkdir -p "$WORK/noposes" && cp -r "$WORK/data/city-tiny/." "$WORK/noposes/"
rm "$WORK/noposes/mapping/sensors/trajectories.txt"
expect_exit 1 "$TRI" --dataset "$WORK/noposes" --features "$RUN/sift-mapping.h5" -o "$WORK/gm.h5"
expect_lines "$ERR" 1 "database without poses: one line"
expect_contains "$ERR" "needs the database poses" "missing poses named"
CHECKS=$((CHECKS + 1)); [[ ! -e "$WORK/gm.h5" ]] || fail "a model without poses was written"
printf 'not hdf5' >"$WORK/junk-model.h5"
expect_exit 1 "$LR" "${LR_ARGS[@]}" --variant global --model "$WORK/junk-model.h5" -o "$WORK/lr/g.jsonl"
expect_lines "$ERR" 1 "corrupt model: one line"
expect_contains "$ERR" "junk-model.h5" "corrupt model named"
expect_exit 2 "$LR" "${LR_ARGS[@]}" --variant sfm-init --model "$WORK/junk-model.h5" -o "$WORK/lr/g.jsonl"
# Database-pose priors need sfm-init with the p3p registrar (the adjusted model is vloc's own).
expect_exit 2 "$LR" "${LR_ARGS[@]}" --variant sfm --database-pose-sigma-m 3 -o "$WORK/lr/p.jsonl"
expect_contains "$ERR" "--database-pose-sigma-m needs" "pose priors without sfm-init refused"
expect_exit 2 "$LR" "${LR_ARGS[@]}" --variant sfm-init --registrar p3p --database-pose-sigma-m -1 -o "$WORK/lr/p.jsonl"
# Guided matching guides vloc's P3P registrar: refused with COLMAP's, and out of range.
expect_exit 2 "$LR" "${LR_ARGS[@]}" --variant sfm-init --registrar colmap --guided-matching-px 8 -o "$WORK/lr/p.jsonl"
expect_contains "$ERR" "--guided-matching-px needs" "guided matching without the p3p registrar refused"
expect_exit 2 "$LR" "${LR_ARGS[@]}" --variant sfm-init --registrar p3p --guided-matching-px 8 --guided-min-inliers 3 -o "$WORK/lr/p.jsonl"
expect_lines "$ERR" 1 "guided matching below P3P's minimum: one line"
expect_exit 2 "$LR" "${LR_ARGS[@]}" --variant sfm --direct-matching-ratio 0.8 -o "$WORK/lr/p.jsonl"
expect_contains "$ERR" "--direct-matching-ratio needs" "direct matching without sfm-init refused"
expect_exit 2 "$LR" "${LR_ARGS[@]}" --variant sfm-init --registrar p3p --direct-matching-ratio 1.2 -o "$WORK/lr/p.jsonl"
expect_lines "$ERR" 1 "a direct-matching ratio above 1: one line"
expect_exit 2 "$LR" "${LR_ARGS[@]}" --variant sfm-init --spatial-fill -1 -o "$WORK/lr/p.jsonl"
expect_contains "$ERR" "--spatial-fill must be >= 0" "a negative spatial fill refused"
printf '#!/bin/sh\n[ "$1" = help ] && exit 0\necho "F1213 something broke" >&2; exit 3\n' >"$WORK/fakecolmap"
chmod +x "$WORK/fakecolmap"
expect_exit 1 "$LR" "${LR_ARGS[@]}" -o "$WORK/lr/y.jsonl" --colmap "$WORK/fakecolmap" --shard 0/6
expect_contains "$ERR" "COLMAP failed on all" "a failing COLMAP is a clear error"
CHECKS=$((CHECKS + 1)); grep -q 'exited 3: F1213 something broke' "$WORK"/lr/y.shard-0-of-6.jsonl* || fail "COLMAP's exit and last line recorded"

# Nothing to do the second time.
expect_exit 0 "${MK[@]}"
CHECKS=$((CHECKS + 1)); [[ "$OUT" != *"vloc-"*"--config"* ]] || fail "second make reran a stage: $OUT"

# A newer shortlist reruns rerank and evaluate only.
sleep 1; touch "$RUN/densevlad/shortlist.txt"
expect_exit 0 "${MK[@]}"
expect_contains "$OUT" "/vloc-rerank " "rerank rerun"
expect_contains "$OUT" "/vloc-evaluate " "evaluate rerun"
CHECKS=$((CHECKS + 1)); [[ "$OUT" != *"/vloc-extract "* && "$OUT" != *"/vloc-retrieve "* ]] || fail "upstream rerun: $OUT"

# `make rerank` reruns that stage alone; upstream files are untouched.
before=$(stat -c %Y "$RUN/sift-query.h5" "$RUN/densevlad/shortlist.txt")
cp "$RUN/densevlad/rerank.txt" "$WORK/rerank.reference.txt"
cp "$RUN/densevlad/rerank.sr.txt" "$WORK/sr.reference.txt"
expect_exit 0 "${MK[@]}" rerank
expect_contains "$OUT" "/vloc-rerank " "make rerank runs the stage"
CHECKS=$((CHECKS + 1)); [[ "$OUT" != *"/vloc-evaluate "* ]] || fail "make rerank ran evaluate"
CHECKS=$((CHECKS + 1)); [[ "$before" == "$(stat -c %Y "$RUN/sift-query.h5" "$RUN/densevlad/shortlist.txt")" ]] || fail "make rerank touched upstream files"
CHECKS=$((CHECKS + 1)); cmp -s "$RUN/densevlad/rerank.txt" "$WORK/rerank.reference.txt" || fail "rerank is not reproducible"

# Shards: SHARDS=3 with -j3 gives the unsharded results byte for byte.
expect_exit 0 "${MK[@]}" -j3 SHARDS=3 RUN="$WORK/sharded" "$WORK/sharded/densevlad/rerank.txt"
for f in rerank.txt rerank.nn.txt rerank.sr.txt; do
  CHECKS=$((CHECKS + 1)); cmp -s "$WORK/sharded/densevlad/$f" "$RUN/densevlad/$f" || fail "sharded $f differs"
done
CHECKS=$((CHECKS + 1)); [[ -s "$WORK/sharded/densevlad/rerank.matches.h5" ]] || fail "merged matches"

# A rerank killed mid-run leaves no output, only its .partial, and the rerun resumes.
BASE=(--config "$SRC/configs/rerank/tiny.toml" --dataset "$WORK/data/city-tiny"
      --query-features "$RUN/sift-query.h5" --threads 1)
ARGS=("${BASE[@]}" --pairs "$RUN/densevlad/shortlist.txt" --database-features "$RUN/sift-mapping.h5")
"$RERANK" "${ARGS[@]}" -o "$WORK/killed/rerank.txt" 2>/dev/null &
pid=$!
for _ in $(seq 1 400); do
  [[ -f "$WORK/killed/rerank.details.jsonl.partial" ]] && (( $(grep -c '' "$WORK/killed/rerank.details.jsonl.partial") >= 4 )) && break
  sleep 0.02
done
kill -9 "$pid" 2>/dev/null; wait "$pid" 2>/dev/null
CHECKS=$((CHECKS + 1)); [[ ! -e "$WORK/killed/rerank.txt" && ! -e "$WORK/killed/rerank.sr.txt" ]] || fail "killed rerank left outputs"
CHECKS=$((CHECKS + 1)); [[ -e "$WORK/killed/rerank.details.jsonl.partial" ]] || fail "killed rerank kept no partial"
expect_exit 0 "$RERANK" "${ARGS[@]}" -o "$WORK/killed/rerank.txt"
expect_contains "$ERR" "resuming:" "resumed after the kill"
CHECKS=$((CHECKS + 1)); cmp -s "$WORK/killed/rerank.sr.txt" "$WORK/sr.reference.txt" || fail "resumed SR poses differ"

# Re-ranking restores the true neighbour: q0000's shortlist reversed puts the best candidate
# last; after re-ranking it is first again.
{ echo "# vloc format: vloc.pairs 1"; grep '^query/q0000.jpg ' "$RUN/densevlad/shortlist.txt" | head -20 | tac; } >"$WORK/reversed.txt"
expect_exit 0 "$RERANK" "${BASE[@]}" --database-features "$RUN/sift-mapping.h5" --pairs "$WORK/reversed.txt" -o "$WORK/reversed/rerank.txt"
want=$(grep -m1 '^query/q0000.jpg ' "$RUN/densevlad/rerank.txt" | cut -d' ' -f2)
got=$(grep -m1 '^query/q0000.jpg ' "$WORK/reversed/rerank.txt" | cut -d' ' -f2)
CHECKS=$((CHECKS + 1)); [[ -n "$want" && "$got" == "$want" ]] || fail "re-ranked top is '$got', expected '$want'"
CHECKS=$((CHECKS + 1)); [[ "$(grep '^query/q0000.jpg ' "$WORK/reversed.txt" | head -1 | cut -d' ' -f2)" != "$want" ]] || fail "the reversed list should not start with the answer"
echo "re-ranking: the top of q0000 (${want}) was last of 20 in the reversed shortlist, first after re-ranking: ${got}"

# A query image without any feature (a blank picture) is recorded as unverified.
cp -r "$WORK/data/city-tiny" "$WORK/blank"
oiiotool --pattern constant:color=0.5,0.5,0.5 400x300 3 -d uint8 -o "$WORK/blank/query/sensors/records_data/query/q0001.jpg"
expect_exit 0 "$BIN/extract/vloc-extract" --config "$SRC/configs/extract-sift/tiny.toml" --dataset "$WORK/blank" --part query --feature sift -o "$WORK/blank-query.h5"
expect_exit 0 "$RERANK" --config "$SRC/configs/rerank/tiny.toml" --dataset "$WORK/blank" --query-features "$WORK/blank-query.h5" \
  --database-features "$RUN/sift-mapping.h5" --pairs "$RUN/densevlad/shortlist.txt" -o "$WORK/blank/rerank.txt"
CHECKS=$((CHECKS + 1)); grep '"name":"query/q0001.jpg"' "$WORK/blank/rerank.details.jsonl" | grep -q '"keypoints":0' || fail "blank query has features?"
CHECKS=$((CHECKS + 1)); grep '"name":"query/q0001.jpg"' "$WORK/blank/rerank.details.jsonl" | grep -q '"status":"unverified"' || fail "blank query not marked unverified"

# Empty shortlists are recorded per query; no pose, no crash.
echo "# vloc format: vloc.pairs 1" >"$WORK/empty.txt"
expect_exit 0 "$RERANK" "${BASE[@]}" --database-features "$RUN/sift-mapping.h5" --pairs "$WORK/empty.txt" -o "$WORK/empty/rerank.txt"
CHECKS=$((CHECKS + 1)); [[ $(grep -c '"status":"empty_shortlist"' "$WORK/empty/rerank.details.jsonl") == 24 ]] || fail "24 empty shortlists recorded"
CHECKS=$((CHECKS + 1)); [[ $(grep -vc '^#' "$WORK/empty/rerank.sr.txt") == 0 ]] || fail "no SR pose without a shortlist"
# ... and evaluate counts them as failures.
expect_exit 0 "$EVALUATE" --dataset "$WORK/data/city-tiny" -m "SR=$WORK/empty/rerank.sr.txt" -o "$WORK/eval-empty"
expect_contains "$OUT" "0/24" "missing poses are failures"
# A shortlisted query without features, a corrupt feature file, a bad threshold list.
echo "query/nope.jpg db/p0000_y000_p10.jpg 0.5" >>"$WORK/empty.txt"
expect_exit 1 "$RERANK" "${BASE[@]}" --database-features "$RUN/sift-mapping.h5" --pairs "$WORK/empty.txt" -o "$WORK/bad/rerank.txt"
expect_lines "$ERR" 1 "one-line error"
expect_contains "$ERR" "query/nope.jpg" "the query is named"
echo "garbage" >"$WORK/garbage.h5"
expect_exit 1 "$RERANK" "${BASE[@]}" --pairs "$RUN/densevlad/shortlist.txt" --database-features "$WORK/garbage.h5" -o "$WORK/bad/rerank.txt"
expect_contains "$ERR" "garbage.h5" "corrupt features named"
CHECKS=$((CHECKS + 1)); [[ ! -e "$WORK/bad/rerank.txt" ]] || fail "failed rerank left an output"
expect_exit 2 "$RERANK" "${ARGS[@]}" --geometry affine -o "$WORK/bad/rerank.txt"
expect_exit 2 "$EVALUATE" --dataset "$WORK/data/city-tiny" -m "$RUN/densevlad/rerank.sr.txt" -o "$WORK/e" --thresholds "5"
expect_exit 1 "$EVALUATE" --dataset "$WORK/data/city-tiny" -m "X=$WORK/none.txt" -o "$WORK/e"
expect_lines "$ERR" 1 "missing poses: one line"

# The BoW/HE pipeline (own vocabulary and features; the SIFT features are reused).
expect_exit 0 "${MK[@]}" PIPELINES="outdoor-bow"
expect_contains "$(cat "$RUN/report/table.md")" "| BoW-SR |" "BoW-SR row"
CHECKS=$((CHECKS + 1)); [[ -s "$RUN/bow/rerank.sr.txt" && -s "$RUN/bow-model.h5" ]] || fail "BoW artifacts missing"
# The stage table lists this pipeline's stages only, not the DenseVLAD run's sidecars beside.
expect_contains "$(cat "$RUN/report/table.txt")" "bow-model.h5" "BoW training in the stage table"
CHECKS=$((CHECKS + 1))
! grep -q "densevlad-model.h5" "$RUN/report/table.txt" || fail "stale DenseVLAD stages in the BoW report"
bow30=$(awk '$1 == "BoW-SR" {print $7}' "$RUN/report/table.txt")
CHECKS=$((CHECKS + 1)); awk "BEGIN{exit !(${bow30:-0} >= 30)}" || fail "BoW-SR recall at 30 m, 20° is ${bow30:-?}%"

# A learned descriptor from a user-supplied network (a tiny ONNX model built here).
expect_exit 0 /usr/bin/python3 "$SRC/tests/support/make_tiny_onnx.py" "$WORK/tiny.onnx"
expect_exit 0 "${MK[@]}" PIPELINES="outdoor-learned" LEARNED_MODEL="$WORK/tiny.onnx"
expect_contains "$(cat "$RUN/report/table.md")" "| Learned-SR |" "Learned-SR row"
expect_exit 2 "${MK[@]}" PIPELINES="outdoor-learned"
expect_contains "$ERR" "needs LEARNED_MODEL" "outdoor-learned without a model"

# hloc reads vloc's features and verified matches as its io functions do
# (hloc/utils/io.py: hfile[name]['keypoints']; find_pair with names_to_pair in both orders,
# then matches0 and matching_scores0), with h5py from Debian.
expect_exit 0 /usr/bin/python3 - "$RUN/sift-query.h5" "$RUN/densevlad/rerank.matches.h5" \
  "$RUN/densevlad/rerank.txt" <<'PY'
import sys
import h5py
import numpy as np
features, matches, pairs = sys.argv[1:4]
def names_to_pair(name0, name1, separator='/'):
    return separator.join((name0.replace('/', '-'), name1.replace('/', '-')))
with h5py.File(features, 'r', libver='latest') as f, h5py.File(matches, 'r', libver='latest') as m:
    read = 0
    for line in open(pairs):
        if line.startswith('#'):
            continue
        q, d = line.split()[:2]
        kp = f[q]['keypoints'].__array__()
        assert kp.ndim == 2 and kp.shape[1] == 2, kp.shape
        for a, b, reverse in ((q, d, False), (d, q, True)):
            pair = names_to_pair(a, b)
            if pair in m:
                break
        else:
            continue
        m0 = m[pair]['matches0'].__array__()
        scores = m[pair]['matching_scores0'].__array__()
        assert m0.shape == (kp.shape[0],) and scores.shape == m0.shape and not reverse
        idx = np.where(m0 != -1)[0]
        assert len(idx) > 0 and m0[idx].max() < 100000
        read += 1
    assert read > 0, 'no verified pair read'
PY

# The HTML report renders (headless Chromium screenshot, not blank).
if command -v chromium >/dev/null; then
  CHECKS=$((CHECKS + 1))
  timeout 120 chromium --headless --no-sandbox --disable-gpu --hide-scrollbars \
    --user-data-dir="$WORK/chromium" --window-size=1100,1800 \
    --screenshot="$WORK/report.png" "file://$RUN/report/report.html" >/dev/null 2>&1
  [[ -s "$WORK/report.png" ]] || fail "no screenshot of the report"
  stddev=$(oiiotool "$WORK/report.png" --printstats 2>/dev/null | awk '/Stats StdDev/ {print $3; exit}')
  CHECKS=$((CHECKS + 1)); awk "BEGIN{exit !(${stddev:-0} > 0.05)}" || fail "report screenshot looks blank (stddev ${stddev:-?})"
else
  echo "chromium not installed: report screenshot not checked"
fi
finish
