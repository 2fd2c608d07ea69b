#!/usr/bin/env bash
# The indoor pipelines (thesis ch. 4) through Makefile.eval on the tiny synthetic building:
# SparsePE and DensePE rows in one table with InLoc's thresholds; the easy case (queries that
# are textured database images at their own poses) localized within 5 cm / 1 deg by both, by
# the dense-network path and by DensePV (vloc-verify); pose
# candidates recorded per query; a database without depth records falls back and says why; a
# corrupt depth file is a one-line error naming it.
source "$(dirname "$0")/lib.sh"
SRC="$(cd "$(dirname "$0")/../.." && pwd)"
LR="$BIN/local_reconstruct/vloc-local-reconstruct"
MK=(make --no-print-directory -C "$SRC" -f Makefile.eval NOBUILD=1 BUILD="$BUILD_DIR" CONFIG=tiny
    DATA="$WORK/data" OUT="$WORK/out" PIPELINES="indoor-sparse indoor-dense")

# The tiny building: both rows, every query with a pose, candidates recorded.
expect_exit 0 "${MK[@]}" DATASET="$WORK/data/building-tiny"
expect_contains "$OUT" "0.25 m, 10°" "InLoc thresholds"
RUN="$WORK/out/building-tiny-tiny"
for row in SparsePE DensePE; do
  CHECKS=$((CHECKS + 1))
  awk -v r=$row '$1 == r && $NF == "16/16" {found = 1} END {exit !found}' "$RUN/report/table.txt" ||
    fail "$row row with 16/16 localized missing: $(cat "$RUN/report/table.txt")"
done
for p in sparse dense; do
  CHECKS=$((CHECKS + 1))
  head -1 "$RUN/indoor-$p/lr-rgbd.jsonl" | grep -q '"vloc.pose_candidates"' || fail "$p: format line"
  CHECKS=$((CHECKS + 1))
  [[ $(grep -c '"candidates"' "$RUN/indoor-$p/lr-rgbd.jsonl") == 16 ]] || fail "$p: 16 records"
  CHECKS=$((CHECKS + 1))
  [[ -s "$RUN/indoor-$p/lr-rgbd.poses.txt.prov.json" ]] || fail "$p: poses provenance"
done

# Pose verification variants (thesis Sec. 4.4) on the tiny building: DenseNV/DensePNV on the
# exact query normals vloc-synth writes, +S on its label maps, the scan graph; every row has a
# pose for every query, the details carry the normal scores, the graph links scans.
expect_exit 0 "${MK[@]}" DATASET="$WORK/data/building-tiny" \
  PIPELINES="indoor-dense indoor-pv indoor-pnv indoor-semantic indoor-graph"
for row in DensePV DenseNV DensePNV SparsePE-PV SparsePE-PNV DensePV+S DensePNV+S DensePV-graph DensePNV-graph; do
  CHECKS=$((CHECKS + 1))
  awk -v r="$row" '$1 == r && $NF == "16/16" {found = 1} END {exit !found}' "$RUN/report/table.txt" ||
    fail "$row row with 16/16 localized missing: $(cat "$RUN/report/table.txt")"
done
CHECKS=$((CHECKS + 1))
grep -q '"densenv"' "$RUN/indoor-dense/verify-pnv.details.jsonl" || fail "DensePNV: no densenv"
CHECKS=$((CHECKS + 1))
grep -q '"ignored_cells"' "$RUN/indoor-dense/verify-pv-s.details.jsonl" || fail "+S: nothing ignored"
CHECKS=$((CHECKS + 1))
grep -q '"vloc.scan_graph"' "$RUN/scan-graph.json" && grep -q '"overlap"' "$RUN/scan-graph.json" ||
  fail "scan graph: format or links missing"
CHECKS=$((CHECKS + 1))
grep -q '"scans":2' "$RUN/indoor-dense/verify-pv-graph.details.jsonl" ||
  fail "scan graph: no candidate rendered a linked scan"
VERIFY=("$BIN/verify/vloc-verify" --dataset "$WORK/data/building-tiny"
        --candidates "$RUN/indoor-dense/lr-rgbd.jsonl")
# Normals asked for but not given; an unknown class; a missing normal map (one line naming it).
expect_exit 2 "${VERIFY[@]}" -o "$WORK/v/x.txt" --score densepnv
expect_contains "$ERR" "--query-normals" "normals required"
expect_exit 2 "${VERIFY[@]}" -o "$WORK/v/x.txt" --query-labels "$WORK/data/building-tiny/query/labels" \
  --ignore-classes chairs
expect_contains "$ERR" "transient" "known classes listed"
# Relative DensePV ranks DensePV's cells: with another score it is a usage error.
expect_exit 2 "${VERIFY[@]}" -o "$WORK/v/x.txt" --score densenv --pv-relative \
  --query-normals "$WORK/data/building-tiny/query/normals"
expect_contains "$ERR" "--score densepv" "pv-relative needs densepv"
cp -r "$WORK/data/building-tiny/query/normals" "$WORK/normals"
rm "$WORK/normals/query/q0003.normal.png"
expect_exit 1 "${VERIFY[@]}" -o "$WORK/v/x.txt" --score densenv --query-normals "$WORK/normals" \
  --log-level error
expect_lines "$ERR" 1 "missing normal map: one line"
expect_contains "$ERR" "q0003.normal.png" "missing normal map named"
# Query normals from a user's network (a tiny ONNX model the test builds: every pixel a wall
# facing the camera): every query with a candidate pose verified by DenseNV; a bad layer is one
# line naming it.
/usr/bin/python3 "$SRC/tests/support/make_tiny_normal_onnx.py" "$WORK/normals.onnx"
expect_exit 0 "${VERIFY[@]}" -o "$WORK/v/net.txt" --score densenv --normal-model "$WORK/normals.onnx"
# Every query with a candidate pose is verified (as many as by DensePV).
want=$(grep -c '"status":"verified"' "$RUN/indoor-dense/verify-pv.details.jsonl")
CHECKS=$((CHECKS + 1))
[[ $want -ge 10 && $(grep -c '"status":"verified"' "$WORK/v/net.details.jsonl") == "$want" ]] &&
  grep -q '"normal_cells"' "$WORK/v/net.details.jsonl" ||
  fail "normal network: not the $want queries of DensePV verified by DenseNV"
expect_exit 1 "${VERIFY[@]}" -o "$WORK/v/x.txt" --score densenv --normal-model "$WORK/normals.onnx" \
  --normal-layer conv9 --log-level error
expect_lines "$ERR" 1 "unknown normal layer: one line"
expect_contains "$ERR" "conv9" "unknown normal layer named"
expect_exit 2 "${VERIFY[@]}" -o "$WORK/v/x.txt" --score densenv --normal-model "$WORK/normals.onnx" \
  --query-normals "$WORK/normals"

# The easy case: database images as queries, at their own poses.
/usr/bin/python3 "$SRC/tests/support/make_selfquery_dataset.py" "$WORK/data/building-tiny" \
  "$WORK/data/selfquery" 6
expect_exit 0 "${MK[@]}" DATASET="$WORK/data/selfquery"
SELF="$WORK/out/selfquery-tiny/report/errors.csv"
# Every query within 5 cm and 1 deg (errors.csv: method,query,localized,m,deg), each localized
# by its own candidates, not by the fallback.
for row in DensePE SparsePE; do
  bad=$(awk -F, -v r=$row '$1 == r && !($3 == 1 && $4 < 0.05 && $5 < 1.0)' "$SELF" | wc -l)
  n=$(awk -F, -v r=$row '$1 == r' "$SELF" | wc -l)
  CHECKS=$((CHECKS + 1))
  [[ $n == 6 && $bad == 0 ]] || fail "$row easy case: $bad of $n queries beyond 5 cm / 1 deg"
done
for p in sparse dense; do
  CHECKS=$((CHECKS + 1))
  [[ $(grep -c '"status":"localized"' "$WORK/out/selfquery-tiny/indoor-$p/lr-rgbd.jsonl") == 6 ]] ||
    fail "$p easy case: not every query localized by its candidates"
done

# --correspondences: every candidate's lifted correspondences, one file per query, whose inlier
# flags agree with the candidates' inlier counts; against the exact poses of the easy case the
# inliers of the query's own database image lie on their true projections.
S="$WORK/out/selfquery-tiny"
expect_exit 0 "$LR" --config "$SRC/configs/local-reconstruct/rgbd-sparse.toml" \
  --dataset "$WORK/data/selfquery" --pairs "$S/indoor-sparse/rerank.txt" \
  --query-features "$S/sift-query.h5" --database-features "$S/sift-mapping.h5" \
  --anchor-poses "$S/indoor-sparse/rerank.sr.txt" -o "$WORK/corr/lr.jsonl" \
  --correspondences "$WORK/corr/c"
CHECKS=$((CHECKS + 1))
[[ $(ls "$WORK/corr/c" | wc -l) == 6 ]] || fail "correspondences: 6 files"
/usr/bin/python3 - "$WORK/corr/lr.jsonl" "$WORK/corr/c" <<'PY' || fail "correspondences: inlier flags"
import json, os, sys
records = [json.loads(l) for l in open(sys.argv[1])][1:]
for r in records:
    name = r["name"].replace("/", "_").rsplit(".", 1)[0] + ".txt"
    lines = [l for l in open(os.path.join(sys.argv[2], name)) if not l.startswith("#")]
    for c in r["candidates"]:
        flags = [l.split(",")[-1].strip() for l in lines if l.split(",")[0] == c["image"]]
        assert len(flags) == c["lifted"], (r["name"], c["image"], len(flags), c["lifted"])
        assert flags.count("1") == c["inliers"], (r["name"], c["image"])
PY
CHECKS=$((CHECKS + 1))
(cd "$SRC/bench/localize" && /usr/bin/python3 correspondence_error.py "$WORK/data/selfquery" \
  SparsePE="$WORK/corr/c,$WORK/corr/lr.jsonl") > "$WORK/corr/table.txt" ||
  fail "correspondence_error.py failed"
awk '$1 == "SparsePE" && $2 >= 6 && $4 < 0.5 && $7 < 0.05 {ok = 1} END {exit !ok}' \
  "$WORK/corr/table.txt" || fail "correspondences: easy case not exact: $(cat "$WORK/corr/table.txt")"

# DensePE refined by warping (rgbd-dense-warp.toml): the easy case stays exact, and every chosen
# candidate records its warp rounds.
expect_exit 0 "$LR" --config "$SRC/configs/local-reconstruct/rgbd-dense-warp.toml" \
  --dataset "$WORK/data/selfquery" --pairs "$S/indoor-dense/rerank.txt" \
  --query-features "$S/dense-query.h5" --database-features "$S/dense-mapping.h5" \
  --anchor-poses "$S/indoor-dense/rerank.sr.txt" -o "$WORK/warp/lr.jsonl"
expect_exit 0 "$BIN/evaluate/vloc-evaluate" --dataset "$WORK/data/selfquery" --thresholds indoor \
  --method Warp="$WORK/warp/lr.poses.txt" -o "$WORK/warp/report"
CHECKS=$((CHECKS + 1))
awk -F, '$1 == "Warp" && $3 == 1 && $4 < 0.05 && $5 < 1.0' "$WORK/warp/report/errors.csv" |
  wc -l | grep -qx 6 || fail "warp: easy case beyond 5 cm / 1 deg: $(cat "$WORK/warp/report/table.txt")"
/usr/bin/python3 - "$WORK/warp/lr.jsonl" <<'PY' || fail "warp: rounds not recorded"
import json, sys
records = list(map(json.loads, open(sys.argv[1])))[1:]
chosen = [r["candidates"][r["best"]] for r in records if "best" in r]
assert len(chosen) == 6, len(chosen)
assert all(c["warp"]["rounds"] >= 1 and c["warp"]["inliers"] >= 12 for c in chosen), chosen
PY

# DensePE with a user's network (a tiny two-output ONNX model the test builds): coarse level
# extracted, fine level computed by local-reconstruct; the easy case is localized exactly.
EXTRACT="$BIN/extract/vloc-extract"
RERANK="$BIN/rerank/vloc-rerank"
/usr/bin/python3 "$SRC/tests/support/make_tiny_dense_onnx.py" "$WORK/dense.onnx"
for part in mapping query; do
  expect_exit 0 "$EXTRACT" --dataset "$WORK/data/selfquery" --part $part --feature dense-net \
    --model "$WORK/dense.onnx" --dense-layer coarse -o "$WORK/net/$part.h5"
done
expect_exit 0 "$RERANK" --config "$SRC/configs/rerank/indoor-dense.toml" --dataset "$WORK/data/selfquery" \
  --pairs "$S/densevlad/shortlist.txt" --query-features "$WORK/net/query.h5" \
  --database-features "$WORK/net/mapping.h5" -o "$WORK/net/rerank.txt"
NET_ARGS=(--config "$SRC/configs/local-reconstruct/rgbd-dense.toml" --dataset "$WORK/data/selfquery"
          --pairs "$WORK/net/rerank.txt" --query-features "$WORK/net/query.h5"
          --database-features "$WORK/net/mapping.h5" --anchor-poses "$WORK/net/rerank.sr.txt")
expect_exit 0 "$LR" "${NET_ARGS[@]}" -o "$WORK/net/lr.jsonl" --dense-model "$WORK/dense.onnx" \
  --dense-layers coarse,fine
CHECKS=$((CHECKS + 1))
[[ $(grep -c '"status":"localized"' "$WORK/net/lr.jsonl") == 6 ]] || fail "network: 6 localized"
expect_exit 0 "$BIN/evaluate/vloc-evaluate" --dataset "$WORK/data/selfquery" --thresholds indoor \
  --method Net=$WORK/net/lr.poses.txt -o "$WORK/net/report"
CHECKS=$((CHECKS + 1))
grep -q '^Net *100.0 *100.0 *100.0' "$WORK/net/report/table.txt" || fail "network: easy case at 0.25 m: $(cat "$WORK/net/report/table.txt")"
# The network's matches refined by warping (the warp searches dense RootSIFT query cells).
expect_exit 0 "$LR" "${NET_ARGS[@]}" -o "$WORK/net/lr-warp.jsonl" --dense-model "$WORK/dense.onnx" \
  --dense-layers coarse,fine --dense-warp-rounds 2
/usr/bin/python3 - "$WORK/net/lr-warp.jsonl" <<'PY' || fail "network + warp: every chosen candidate refined"
import json, sys
records = [json.loads(l) for l in open(sys.argv[1]) if not l.startswith("#")]
chosen = [r["candidates"][r["best"]] for r in records if "best" in r]
assert len(chosen) == 6, len(chosen)
assert all(c["warp"]["rounds"] >= 1 and c["warp"]["inliers"] >= 12 for c in chosen), chosen
PY
# The network's coarse level alone: the fine level is dense RootSIFT.
expect_exit 0 "$LR" "${NET_ARGS[@]}" -o "$WORK/net/lr-coarse.jsonl" --dense-model "$WORK/dense.onnx" \
  --dense-layers coarse
CHECKS=$((CHECKS + 1))
[[ $(grep -c '"status":"localized"' "$WORK/net/lr-coarse.jsonl") == 6 ]] || fail "network coarse level: 6 localized"
expect_exit 2 "$LR" "${NET_ARGS[@]}" -o "$WORK/net/bad.jsonl" --dense-model "$WORK/dense.onnx" \
  --dense-layers coarse,fine,coarse
expect_exit 1 "$LR" "${NET_ARGS[@]}" -o "$WORK/net/bad.jsonl" --dense-model "$WORK/dense.onnx" \
  --dense-layers coarse,conv9 --log-level error
expect_lines "$ERR" 1 "unknown layer: one line"
expect_contains "$ERR" "conv9" "unknown layer named"
expect_exit 2 "$LR" "${NET_ARGS[@]}" -o "$WORK/net/bad.jsonl" --dense-model "$WORK/dense.onnx"
expect_exit 2 "$EXTRACT" --dataset "$WORK/data/selfquery" --part query --feature dense-net \
  --model "$WORK/dense.onnx" -o "$WORK/net/x.h5"

# The learned pipeline with the tiny network: both rows, the easy case at 0.25 m; without
# DENSE_NET make refuses in one line.
expect_exit 0 "${MK[@]}" DATASET="$WORK/data/selfquery" PIPELINES="indoor-learned" \
  DENSE_NET="$WORK/dense.onnx"
for row in DensePE-learned DensePE-learned-warp; do
  CHECKS=$((CHECKS + 1))
  awk -v r=$row '$1 == r && $2 == "100.0" && $NF == "6/6" {found = 1} END {exit !found}' \
    "$WORK/out/selfquery-tiny/report/table.txt" ||
    fail "$row: easy case: $(cat "$WORK/out/selfquery-tiny/report/table.txt")"
done
expect_exit 2 "${MK[@]}" DATASET="$WORK/data/selfquery" PIPELINES="indoor-learned"
expect_contains "$ERR" "indoor-learned needs DENSE_NET" "learned pipeline without a network"

# DensePV on the easy case: the verified pose of each query is its own database view.
expect_exit 0 "${MK[@]}" DATASET="$WORK/data/selfquery" PIPELINES="indoor-dense indoor-pv"
bad=$(awk -F, '$1 == "DensePV" && !($3 == 1 && $4 < 0.05 && $5 < 1.0)' "$SELF" | wc -l)
n=$(awk -F, '$1 == "DensePV"' "$SELF" | wc -l)
CHECKS=$((CHECKS + 1))
[[ $n == 6 && $bad == 0 ]] || fail "DensePV easy case: $bad of $n queries beyond 5 cm / 1 deg"
CHECKS=$((CHECKS + 1))
[[ $(grep -c '"status":"verified"' "$WORK/out/selfquery-tiny/indoor-dense/verify-pv.details.jsonl") == 6 ]] ||
  fail "DensePV easy case: not every query verified"
PV="$WORK/out/selfquery-tiny/indoor-dense/verify-pv.details.jsonl"
CHECKS=$((CHECKS + 1))
head -1 "$PV" | grep -q '"vloc.verification"' || fail "DensePV: format line"
# Relative DensePV on the easy case too, and its score recorded per candidate.
bad=$(awk -F, '($1 == "DensePV-rel" || $1 == "DensePV-rel-20" || $1 == "SparsePE-PV-rel") &&
               !($3 == 1 && $4 < 0.05 && $5 < 1.0)' "$SELF" | wc -l)
n=$(awk -F, '$1 == "DensePV-rel" || $1 == "DensePV-rel-20" || $1 == "SparsePE-PV-rel"' "$SELF" | wc -l)
CHECKS=$((CHECKS + 1))
[[ $n == 18 && $bad == 0 ]] || fail "relative DensePV easy case: $bad of $n beyond 5 cm / 1 deg"
CHECKS=$((CHECKS + 1))
grep -q '"relative":' "$WORK/out/selfquery-tiny/indoor-dense/verify-pv-rel.details.jsonl" ||
  fail "relative DensePV: no relative score recorded"
# The rendering at a database view's exact pose reproduces it: PSNR of the really rendered
# pixels >= 27 dB (measured 29.0-30.3 dB: every 2nd pixel of the scan as 2 px splats, i.e. a
# half-resolution copy, against the JPEG; a wrong pose or a misregistered scan gives < 20).
CHECKS=$((CHECKS + 1))
/usr/bin/python3 - "$PV" <<'PY' || fail "DensePV easy case: rendering PSNR below 27 dB"
import json, sys
records = [json.loads(l) for l in open(sys.argv[1]).read().splitlines()[1:]]
psnr = [r["candidates"][r["best"]]["psnr"] for r in records]
print("PSNR at the true poses: " + " ".join("%.1f" % p for p in psnr))
sys.exit(0 if len(psnr) == 6 and min(psnr) >= 27 else 1)
PY
CHECKS=$((CHECKS + 1))
[[ $(ls "$WORK/out/selfquery-tiny/indoor-dense/verify-pv.pictures" | wc -l) == 6 ]] ||
  fail "DensePV: pictures"
# A candidate rendered from behind the scan is an empty rendering, the query falls back.
/usr/bin/python3 - "$WORK/out/selfquery-tiny/indoor-dense/lr-rgbd.jsonl" "$WORK/behind.jsonl" <<'PY'
import json, sys
lines = open(sys.argv[1]).read().splitlines()
out = [lines[0]]
for line in lines[1:]:
    r = json.loads(line)
    for c in r["candidates"]:
        if "cam_from_world" in c:
            c["cam_from_world"][4:7] = [0.0, 0.0, -1000.0]  # 1 km in front: nothing visible
    out.append(json.dumps(r))
open(sys.argv[2], "w").write("\n".join(out) + "\n")
PY
expect_exit 0 "$BIN/verify/vloc-verify" --dataset "$WORK/data/selfquery" \
  --candidates "$WORK/behind.jsonl" -o "$WORK/behind/pv.txt"
CHECKS=$((CHECKS + 1))
[[ $(grep -c '"status":"fallback_inliers"' "$WORK/behind/pv.details.jsonl") == 6 ]] ||
  fail "empty renderings: fallback to the inlier ranking"
expect_contains "$(cat "$WORK/behind/pv.details.jsonl")" '"empty_rendering"' "empty rendering recorded"
expect_exit 2 "$BIN/verify/vloc-verify" --dataset "$WORK/data/selfquery" \
  --candidates "$WORK/behind.jsonl" -o "$WORK/behind/x.txt" --pv-width-px 12

# No depth records: every candidate says so, every query falls back to the SR pose, exit 0.
cp -r "$WORK/data/selfquery" "$WORK/data/nodepth"
head -2 "$WORK/data/selfquery/mapping/sensors/records_depth.txt" \
  >"$WORK/data/nodepth/mapping/sensors/records_depth.txt"
ARGS=(--config "$SRC/configs/local-reconstruct/rgbd-sparse.toml"
      --pairs "$WORK/out/selfquery-tiny/indoor-sparse/rerank.txt"
      --query-features "$WORK/out/selfquery-tiny/sift-query.h5"
      --database-features "$WORK/out/selfquery-tiny/sift-mapping.h5"
      --anchor-poses "$WORK/out/selfquery-tiny/indoor-sparse/rerank.sr.txt")
expect_exit 0 "$LR" "${ARGS[@]}" --dataset "$WORK/data/nodepth" -o "$WORK/nodepth/lr.jsonl"
CHECKS=$((CHECKS + 1))
[[ $(grep -c '"status":"fallback"' "$WORK/nodepth/lr.jsonl") == 6 ]] || fail "no depth: 6 fallbacks"
expect_contains "$(cat "$WORK/nodepth/lr.jsonl")" '"status":"no_depth"' "no_depth recorded"
CHECKS=$((CHECKS + 1))
[[ $(grep -vc '^#' "$WORK/nodepth/lr.poses.txt") == 6 ]] || fail "fallback poses written"

# A corrupt depth map of a candidate: one line naming the file, no output.
cp -r "$WORK/data/selfquery" "$WORK/data/corrupt"
# The first candidate of the first query (vloc-synth names depth maps <image stem>.depth.png).
depth=$(awk 'NR == 2 {print $2}' "$WORK/out/selfquery-tiny/indoor-sparse/rerank.txt" | sed 's/\.jpg$/.depth.png/')
printf 'not a png' >"$WORK/data/corrupt/mapping/sensors/records_data/$depth"
expect_exit 1 "$LR" "${ARGS[@]}" --dataset "$WORK/data/corrupt" -o "$WORK/corrupt/lr.jsonl" \
  --log-level error
expect_lines "$ERR" 1 "corrupt depth: one line"
expect_contains "$ERR" "$(basename "$depth")" "corrupt depth: the file is named"
CHECKS=$((CHECKS + 1)); [[ ! -e "$WORK/corrupt/lr.jsonl" ]] || fail "corrupt depth: output written"

# Bad options are usage errors.
expect_exit 2 "$LR" "${ARGS[@]}" --dataset "$WORK/data/selfquery" -o "$WORK/x.jsonl" --variant rgbd \
  --matcher fancy
expect_exit 2 "$LR" "${ARGS[@]}" --dataset "$WORK/data/selfquery" -o "$WORK/x.jsonl" \
  --pnp-solver p4p
expect_exit 2 "$LR" "${ARGS[@]}" --dataset "$WORK/data/selfquery" -o "$WORK/x.jsonl" \
  --variant sfm --correspondences "$WORK/x-corr"
expect_exit 2 "$LR" "${ARGS[@]}" --dataset "$WORK/data/selfquery" -o "$WORK/x.jsonl" \
  --dense-warp-rounds 2
finish
