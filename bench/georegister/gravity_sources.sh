#!/usr/bin/env bash
# 5DoF geo-registration when the database has no orientations (docs/OUTDOOR.md, "Gravity for
# 5DoF"): the same SR-SfM local models (a run's densevlad/lr-sfm.jsonl) registered
#   5dof-orientations   gravity from the known database orientations (the dataset as it is)
#   5dof-accelerometer  gravity from phone accelerometer readings (kapture
#                       records_accelerometer.txt: the true up tilted by SIGMA degrees)
#   5dof-upright        the upright prior (mean image-down axis of the model's cameras)
#   7dof                a full similarity
# where the last three read a copy of the database without trajectories (positions from GNSS
# only). Prints one evaluation table and the camera up-vector error of the registered queries.
#   bash bench/georegister/gravity_sources.sh [DATASET=data/city-small] [OUT=out] [SIGMA=1]
# The run folder must exist: make -f Makefile.eval PIPELINES="outdoor outdoor-sfm".
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
dataset="${1:-data/city-small}"
out="${2:-out}"
sigma="${3:-1}"
bin="${BUILD:-build}/stages"
cd "$root"
run="$out/$(basename "$dataset")-default"
r="$run/densevlad"
for f in "$r/lr-sfm.jsonl" "$r/rerank.sr.txt"; do
  [[ -s "$f" ]] || { echo "missing $f: run make -f Makefile.eval DATASET=$dataset OUT=$out PIPELINES=\"outdoor outdoor-sfm\" first" >&2; exit 2; }
done
work="$run/bench-gravity"
copy="$work/no-orientations"
rm -rf "$copy" && mkdir -p "$copy/mapping/sensors"
cp "$dataset/geo_origin.json" "$copy/"
# The database's sensors files without trajectories.txt, plus an accelerometer per rig whose
# reading is the true up (ground_truth/database_poses.txt where the geotags are noisy, else the
# trajectories) tilted by a Gaussian angle of sigma degrees.
/usr/bin/python3 - "$dataset" "$copy" "$sigma" <<'PY'
import math, os, random, shutil, sys
src, dst, sigma = sys.argv[1], sys.argv[2], float(sys.argv[3])
s, d = os.path.join(src, "mapping", "sensors"), os.path.join(dst, "mapping", "sensors")
def rows(name):
    with open(os.path.join(s, name)) as f:
        return [[v.strip() for v in line.split(",")] for line in f if line.strip() and not line.startswith("#")]
def rot(w, x, y, z):
    n = math.sqrt(w * w + x * x + y * y + z * z); w, x, y, z = w / n, x / n, y / n, z / n
    return [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
rig_of = {r[1]: r[0] for r in rows("rigs.txt")}
truth = {}
gt = os.path.join(src, "ground_truth", "database_poses.txt")
if os.path.exists(gt):
    for line in open(gt):
        if line.strip() and not line.startswith("#"):
            v = line.split(); truth[v[0]] = rot(*map(float, v[1:5]))
else:
    traj = {(r[0], r[1]): rot(*map(float, r[2:6])) for r in rows("trajectories.txt")}
    for t, dev, path in rows("records_camera.txt"):
        truth[path] = traj[(t, rig_of.get(dev, dev))]
rng = random.Random(1)
accel = []
for t, dev, path in rows("records_camera.txt"):
    a, tilt = rng.uniform(0, 2 * math.pi), math.radians(rng.gauss(0, sigma))
    up = [math.sin(tilt) * math.sin(a), -math.sin(tilt) * math.cos(a), math.cos(tilt)]
    R = truth[path]
    reading = [9.80665 * sum(R[i][j] * up[j] for j in range(3)) for i in range(3)]
    accel.append(f"{t}, accelerometer, {reading[0]:.9g}, {reading[1]:.9g}, {reading[2]:.9g}")
for name in os.listdir(s):
    if name.endswith(".txt") and name != "trajectories.txt":
        shutil.copy(os.path.join(s, name), d)
with open(os.path.join(d, "sensors.txt"), "a") as f:
    f.write("accelerometer, , accelerometer\n")
with open(os.path.join(d, "rigs.txt"), "a") as f:
    for rig in sorted(set(rig_of.values())):
        f.write(f"{rig}, accelerometer, 1, 0, 0, 0, 0, 0, 0\n")
with open(os.path.join(d, "records_accelerometer.txt"), "w") as f:
    f.write("# kapture format: 1.1\n# timestamp, device_id, x_acc, y_acc, z_acc\n" + "\n".join(accel) + "\n")
PY
rows=("5dof-orientations:5dof:$dataset:auto" "5dof-accelerometer:5dof:$copy:auto"
      "5dof-upright:5dof:$copy:upright" "7dof:7dof:$copy:auto")
methods=()
ups=()
for row in "${rows[@]}"; do
  IFS=: read -r label preset data gravity <<<"$row"
  "$bin/geo_register/vloc-geo-register" --config "configs/geo-register/$preset.toml" \
    --dataset "$data" --models "$r/lr-sfm.jsonl" --fallback-poses "$r/rerank.sr.txt" \
    --gravity "$gravity" -o "$work/$label.txt" 2>/dev/null
  methods+=(-m "$label=$work/$label.txt")
  ups+=("$label=$work/$label.txt")
  printf '%-20s gravity sources: %s\n' "$label" \
    "$(grep -o '"gravity_source":"[a-z_]*"' "$work/$label.details.jsonl" | sort | uniq -c | tr -s ' ' | tr '\n' ' ')"
done
"$bin/evaluate/vloc-evaluate" --config configs/evaluate/default.toml --dataset "$dataset" \
  "${methods[@]}" -o "$work/report" --examples 0 2>/dev/null | sed -n '1,/^$/p'
/usr/bin/python3 bench/georegister/up_vector.py "$dataset/ground_truth/query_poses.txt" "${ups[@]}"
