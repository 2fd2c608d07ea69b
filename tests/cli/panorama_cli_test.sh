#!/usr/bin/env bash
# Panoramas through the stages (thesis Sec. 2.2): vloc-synth's equirectangular pairs split into
# a database (the b panoramas) and queries (the a ones), PR features (vloc-extract --feature
# pr-sift), and vloc-rerank verifying every query against every database panorama with the
# essential matrix on bearings: each query's own partner (2-10 m away) verified with many
# inliers, panoramas over 20 m apart with few; the pixel models refused with a one-line error,
# and so are the COLMAP stages.
source "$(dirname "$0")/lib.sh"
SYNTH="$BIN/synth/vloc-synth"
EXTRACT="$BIN/extract/vloc-extract"
RERANK="$BIN/rerank/vloc-rerank"
P="$WORK/panoramas"
D="$WORK/dataset"
expect_exit 0 "$SYNTH" --scene panoramas --size tiny -o "$P"

# One kapture per part: the records of the pair's a (query) or b (mapping) panoramas.
for part in mapping query; do
  [[ $part == query ]] && side=a || side=b
  mkdir -p "$D/$part/sensors/records_data/pano"
  cp "$P/sensors/sensors.txt" "$D/$part/sensors/"
  cp "$P"/sensors/records_data/pano/*_$side.jpg "$D/$part/sensors/records_data/pano/"
  awk -F', ' -v s="_$side.jpg" '/^#/ || index($3, s)' "$P/sensors/records_camera.txt" \
    >"$D/$part/sensors/records_camera.txt"
  awk -F', ' 'NR == FNR { if ($0 !~ /^#/) keep[$1] = 1; next } /^#/ || ($1 in keep)' \
    "$D/$part/sensors/records_camera.txt" "$P/sensors/trajectories.txt" \
    >"$D/$part/sensors/trajectories.txt"
  expect_exit 0 "$EXTRACT" --dataset "$D" --part $part --feature pr-sift --pr-rotations 2 \
    -o "$WORK/$part.h5" --threads 2
done
{
  echo "# vloc format: vloc.pairs 1"
  for a in 0 1 2 3 4 5; do
    for b in 0 1 2 3 4 5; do echo "pano/pair0${a}_a.jpg pano/pair0${b}_b.jpg 0.5"; done
  done
} >"$WORK/pairs.txt"
args=(--dataset "$D" --pairs "$WORK/pairs.txt" --query-features "$WORK/query.h5"
  --database-features "$WORK/mapping.h5" --threshold-px 2 --threads 2)
expect_exit 0 "$RERANK" "${args[@]}" --geometry essential -o "$WORK/rerank.txt"
CHECKS=$((CHECKS + 1))
report=$(/usr/bin/python3 - "$WORK/rerank.details.jsonl" "$P/sensors/trajectories.txt" <<'PY'
import json, math, sys
centre = {}  # image -> camera centre, from cam_from_world (qw qx qy qz tx ty tz)
names = {}
for line in open(sys.argv[2].replace("trajectories", "records_camera")):
    if not line.startswith("#"):
        t, _, path = [v.strip() for v in line.split(",")]
        names[t] = path
for line in open(sys.argv[2]):
    if line.startswith("#"):
        continue
    v = [x.strip() for x in line.split(",")]
    w, x, y, z, tx, ty, tz = map(float, v[2:9])
    r = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    centre[names[v[0]]] = [-sum(r[k][i] * (tx, ty, tz)[k] for k in range(3)) for i in range(3)]
bad = []
for line in open(sys.argv[1]):
    r = json.loads(line)
    if "name" not in r:
        continue
    q = r["name"]
    own = next(c for c in r["candidates"] if c["image"] == q.replace("_a.jpg", "_b.jpg"))
    far = [c["inliers"] for c in r["candidates"] if math.dist(centre[q], centre[c["image"]]) > 20]
    # Far pairs: a minimal sample's 8 plus what falls near the epipolar planes by chance.
    if own["outcome"] != "ok" or own["inliers"] < 20 or not far or max(far) > 15:
        bad.append("%s: own %s, pairs over 20 m apart %s" % (q, own, far))
print("; ".join(bad))
PY
)
[[ -z "$report" ]] || fail "essential on bearings: $report"
for model in fundamental homography; do
  expect_exit 2 "$RERANK" "${args[@]}" --geometry $model -o "$WORK/rerank-$model.txt"
  expect_contains "$ERR" "6 query and 6 database images are panoramas, between which the $model model does not hold" "$model refused"
  expect_lines "$ERR" 1 "$model: one error line"
done
# Local reconstruction (COLMAP) and the global model take no panoramas: one line, no crash.
expect_exit 1 "$BIN/local_reconstruct/vloc-local-reconstruct" --dataset "$D" --pairs "$WORK/rerank.txt" \
  --query-features "$WORK/query.h5" --database-features "$WORK/mapping.h5" \
  --anchor-poses "$WORK/rerank.sr.txt" -o "$WORK/lr.jsonl"
expect_contains "$ERR" "does not take panoramas (COLMAP 3.8 has no spherical camera model): 6 images" "local-reconstruct refuses"
expect_lines "$ERR" 1 "local-reconstruct: one error line"
expect_exit 1 "$BIN/triangulate/vloc-triangulate" --dataset "$D" --features "$WORK/mapping.h5" \
  -o "$WORK/model.h5"
expect_contains "$ERR" "does not take panoramas" "triangulate refuses"
# --panorama-width renders the same panoramas (same poses) at another resolution; it is
# refused odd, out of range, or for another scene.
W="$WORK/panoramas-640"
expect_exit 0 "$SYNTH" --scene panoramas --size tiny --panorama-pairs 1 --panorama-width 640 -o "$W"
expect_contains "$(cat "$W/sensors/sensors.txt")" "EQUIRECTANGULAR, 640, 320" "640 x 320 sensor"
expect_contains "$(cat "$W/README.md")" "--panorama-pairs 1 --panorama-width 640" "README's command"
expect_contains "$(cat "$W/synth.json")" '"panorama_width": 640' "synth.json's width"
CHECKS=$((CHECKS + 1))
size=$(iinfo "$W/sensors/records_data/pano/pair00_a.jpg" | awk -F' : ' '{ split($2, a, ","); print a[1] }' | tr -s ' ')
[[ "$size" == " 640 x 320" ]] || fail "640-px panorama is '$size'"
CHECKS=$((CHECKS + 1))
[[ "$(grep pair00_ "$W/sensors/trajectories.txt")" == "$(grep pair00_ "$P/sensors/trajectories.txt")" ]] ||
  fail "the width changed the poses"
for bad in "panoramas --panorama-width 641" "panoramas --panorama-width 32" "slants --panorama-width 640"; do
  expect_exit 2 "$SYNTH" --scene $bad -o "$WORK/bad-width"
  expect_contains "$ERR" "--panorama-width must be an even number of pixels" "$bad refused"
done
finish
