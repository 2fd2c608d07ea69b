#!/usr/bin/python3
"""Camera up-vector error of geo-registered poses (docs/OUTDOOR.md): per method, over the
queries whose pose came from a local model (the details' source), the angle between the
estimated and the true camera up axis (-y of the camera in the world frame) — the roll a 7DoF
registration can give along a straight street, which 5DoF's gravity fixes — and the recall at
5 m / 5 deg (2D) over all queries. The up axis turns with an error of yaw too where the camera
is pitched (by about pitch x yaw error); the tilt is the yaw-free part: the angle between the
estimated and the true world vertical in camera coordinates (column 2 of cam_from_world), the
error that a wrong gravity makes and a wrong heading does not.

  up_vector.py REFERENCE LABEL=POSES[:DETAILS] ...   (DETAILS default: <POSES stem>.details.jsonl)
"""
import json
import math
import sys


def read_poses(path):
    poses = {}
    with open(path) as f:
        for line in f:
            if not line.strip() or line.startswith("#"):
                continue
            v = line.split()
            poses[v[0]] = [float(x) for x in v[1:8]]
    return poses


def rotation(q):  # w, x, y, z -> 3x3 (cam_from_world)
    w, x, y, z = q
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]


def up_axis(pose):  # world direction of the camera's -y: row 1 of R, negated
    r = rotation(pose[:4])
    return [-r[1][0], -r[1][1], -r[1][2]]


def gravity_in_camera(pose):  # the world's up (z) in camera coordinates: column 2 of R
    r = rotation(pose[:4])
    return [r[0][2], r[1][2], r[2][2]]


def centre(pose):
    r = rotation(pose[:4])
    t = pose[4:]
    return [-(r[0][i] * t[0] + r[1][i] * t[1] + r[2][i] * t[2]) for i in range(3)]


def angle_deg(a, b):
    d = sum(x * y for x, y in zip(a, b))
    return math.degrees(math.acos(max(-1.0, min(1.0, d))))


def rotation_error_deg(a, b):
    ra, rb = rotation(a[:4]), rotation(b[:4])
    trace = sum(ra[i][k] * rb[i][k] for i in range(3) for k in range(3))  # tr(Ra^T Rb)
    return math.degrees(math.acos(max(-1.0, min(1.0, (trace - 1) / 2))))


def median(values):
    values = sorted(values)
    if not values:
        return float("nan")
    n = len(values)
    return values[n // 2] if n % 2 else 0.5 * (values[n // 2 - 1] + values[n // 2])


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    reference = read_poses(sys.argv[1])
    print("%-22s %9s %9s %9s %9s %9s %9s %9s" % ("method", "5 m, 5°", "models", "up med °",
                                                 "up p90 °", "up > 2°", "tilt med", "tilt > 2"))
    for spec in sys.argv[2:]:
        label, _, files = spec.partition("=")
        poses_path, _, details_path = files.partition(":")
        if not details_path:
            details_path = poses_path.rsplit(".", 1)[0] + ".details.jsonl"
        poses = read_poses(poses_path)
        from_model = set()
        with open(details_path) as f:
            for line in f:
                if line.strip() and not line.startswith("#"):
                    d = json.loads(line)
                    if d.get("source") == "local_model":
                        from_model.add(d["name"])
        ups, tilts, hits = [], [], 0
        for name, ref in reference.items():
            est = poses.get(name)
            if est is None:
                continue
            c, cr = centre(est), centre(ref)
            if math.hypot(c[0] - cr[0], c[1] - cr[1]) <= 5 and rotation_error_deg(est, ref) <= 5:
                hits += 1
            if name in from_model:
                ups.append(angle_deg(up_axis(est), up_axis(ref)))
                tilts.append(angle_deg(gravity_in_camera(est), gravity_in_camera(ref)))
        ups.sort()
        p90 = ups[int(0.9 * (len(ups) - 1))] if ups else float("nan")
        print("%-22s %8.1f%% %9d %9.2f %9.2f %9d %9.2f %9d" % (
            label, 100.0 * hits / len(reference), len(ups), median(ups), p90,
            sum(u > 2 for u in ups), median(tilts), sum(t > 2 for t in tilts)))


if __name__ == "__main__":
    main()
