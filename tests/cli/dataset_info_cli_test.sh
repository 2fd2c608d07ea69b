#!/usr/bin/env bash
# vloc-dataset-info end to end: a hand-written kapture dataset (as a user would bring one),
# images made by oiiotool; good input, then each kind of bad input.
source "$(dirname "$0")/lib.sh"
TOOL="$BIN/dataset_info/vloc-dataset-info"
D="$WORK/dataset"

mkdir -p "$D/mapping/sensors/records_data/db" "$D/query/sensors/records_data/query"
cat >"$D/mapping/sensors/sensors.txt" <<'TXT'
# kapture format: 1.1
# sensor_device_id, name, sensor_type, [sensor_params]+
cam0, streetview, camera, PINHOLE, 64, 48, 50, 50, 32, 24
gps0, , gnss, EPSG:4326
TXT
cat >"$D/mapping/sensors/rigs.txt" <<'TXT'
# kapture format: 1.1
car, cam0, 1, 0, 0, 0, 0, 0, 0
car, gps0, 1, 0, 0, 0, 0, 0, 0
TXT
cat >"$D/mapping/sensors/trajectories.txt" <<'TXT'
# kapture format: 1.1
0, car, 1, 0, 0, 0, 0, 0, 0
1, car, 1, 0, 0, 0, -5, 0, 0
TXT
cat >"$D/mapping/sensors/records_camera.txt" <<'TXT'
# kapture format: 1.1
0, cam0, db/0000.png
1, cam0, db/0001.png
TXT
cat >"$D/mapping/sensors/records_gnss.txt" <<'TXT'
# kapture format: 1.1
0, gps0, -122.4194, 37.7749, 10, 0, 0
1, gps0, -122.41934, 37.7749, 10, 0, 0
TXT
cat >"$D/query/sensors/sensors.txt" <<'TXT'
# kapture format: 1.1
phone, , camera, SIMPLE_RADIAL, 64, 48, 55, 32, 24, -0.01
TXT
cat >"$D/query/sensors/records_camera.txt" <<'TXT'
# kapture format: 1.1
0, phone, query/q0.png
TXT
cat >"$D/geo_origin.json" <<'TXT'
{"format": "vloc.geo_origin", "version": 1, "utm_zone": 10, "hemisphere": "N",
 "easting_m": 551000.0, "northing_m": 4180000.0, "altitude_m": 0.0}
TXT
for img in mapping/sensors/records_data/db/0000.png mapping/sensors/records_data/db/0001.png \
           query/sensors/records_data/query/q0.png; do
  oiiotool --pattern checker:width=8:height=8 64x48 3 -o "$D/$img" || fail "oiiotool failed"
done

# Good input: text summary, JSON summary and provenance sidecar.
expect_exit 0 "$TOOL" "$D" --json "$WORK/out/info.json"
expect_contains "$OUT" "images: 2 (with pose 2, with GNSS 2, with depth 0)" "mapping summary"
expect_contains "$OUT" "camera phone (camera): SIMPLE_RADIAL 64x48" "query camera"
expect_contains "$OUT" "geo origin: UTM 10N 551000.00 4180000.00" "geo origin"
expect_contains "$OUT" "missing files: 0" "files present"
expect_contains "$(cat "$WORK/out/info.json")" '"format": "vloc.dataset_info"' "json artifact"
expect_contains "$(cat "$WORK/out/info.json.prov.json")" '"tool": "vloc-dataset-info"' "provenance"

# Help and version.
expect_exit 0 "$TOOL" --help
expect_contains "$OUT" "--dataset" "help lists flags"
expect_exit 0 "$TOOL" --version
expect_contains "$OUT" "vloc " "version"

# Usage errors: exit 2, one line.
expect_exit 2 "$TOOL"
expect_contains "$ERR" "vloc-dataset-info: error:" "missing dataset flag"
expect_exit 2 "$TOOL" "$D" --max-depth-maps -1
expect_lines "$ERR" 1 "bad option value"
expect_exit 2 "$TOOL" "$D" --no-such-flag

# Runtime errors: exit 1, one line naming the file.
expect_exit 1 "$TOOL" "$WORK/nothing-here"
expect_lines "$ERR" 1 "missing dataset"
expect_contains "$ERR" "no such dataset folder" "missing dataset"
cp "$D/mapping/sensors/trajectories.txt" "$WORK/trajectories.bak"
printf '# kapture format: 1.1\n0, car, 1, 0, 0, 0, 0, 0\n' >"$D/mapping/sensors/trajectories.txt"
expect_exit 1 "$TOOL" "$D" --json "$WORK/bad/info.json"
expect_lines "$ERR" 1 "malformed trajectories"
expect_contains "$ERR" "trajectories.txt:2: expected 9 fields" "line number in error"
CHECKS=$((CHECKS + 1))
[[ ! -e "$WORK/bad" ]] || fail "a failed run must not leave output"
cp "$WORK/trajectories.bak" "$D/mapping/sensors/trajectories.txt"
sed -i 's/1.1/7.0/' "$D/query/sensors/sensors.txt"
expect_exit 1 "$TOOL" "$D"
expect_contains "$ERR" "kapture format 7.0 is not supported" "future kapture version"
sed -i 's/7.0/1.1/' "$D/query/sensors/sensors.txt"

# A missing image is reported, not fatal.
rm "$D/query/sensors/records_data/query/q0.png"
expect_exit 0 "$TOOL" "$D"
expect_contains "$OUT" "missing files: 1 query/q0.png" "missing image reported"

finish
