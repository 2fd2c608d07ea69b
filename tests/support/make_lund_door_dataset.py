#!/usr/bin/env python3
"""Makes a kapture dataset of the twelve real Lund door photographs (tests/data/lund_door) whose
database poses carry geotag-like noise: the case of SfM init. on GPS-noisy database poses
(docs/OUTDOOR.md, "Street captures") on real photographs (tests/cli/lund_door_cli_test.sh).

    make_lund_door_dataset.py DATA OUT SIGMA [SIGMA_DEG=2] [SEED=1]

DATA: tests/data/lund_door (the photos downscaled to 324x484, poses.txt: COLMAP's reference
poses, vloc.poses). OUT gets mapping/ (the database: every photo but DSC_0003, 0006, 0009, at
poses whose camera centres are moved by SIGMA per axis and rotated by SIGMA_DEG about a random
axis, both Gaussian), query/ (those three, no poses) and ground_truth/ (the reference poses of
both). The model's unit is about a metre; the photos are 0.85-1.55 apart.

Standard library only.
"""
import math
import os
import random
import shutil
import sys

QUERIES = ("dsc_0003.jpg", "dsc_0006.jpg", "dsc_0009.jpg")
# COLMAP's SIMPLE_RADIAL reference camera (1296x1936, f 2435.38, k -0.0336), scaled by 1/4.
CAMERA = "SIMPLE_RADIAL, 324, 484, 608.845, 162, 242, -0.0336422"
HEADER = "# kapture format: 1.1\n"


def qmul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def rotate(q, v):
    w, x, y, z = qmul(qmul(q, (0.0,) + tuple(v)), (q[0], -q[1], -q[2], -q[3]))
    return (x, y, z)


def noisy(pose, rng, sigma, sigma_deg):
    """cam_from_world (q, t) with the centre moved and the orientation turned."""
    q, t = pose[:4], pose[4:]
    qc = (q[0], -q[1], -q[2], -q[3])
    centre = [-c for c in rotate(qc, t)]
    centre = [c + rng.gauss(0, sigma) for c in centre]
    axis = [rng.gauss(0, 1) for _ in range(3)]
    norm = math.sqrt(sum(a * a for a in axis))
    angle = math.radians(rng.gauss(0, sigma_deg))
    turn = (math.cos(angle / 2),) + tuple(math.sin(angle / 2) * a / norm for a in axis)
    q = qmul(turn, q)
    t = [-c for c in rotate(q, centre)]
    return list(q) + t


def write(path, lines):
    with open(path, "w") as f:
        f.write(HEADER + "".join(line + "\n" for line in lines))


def main():
    if len(sys.argv) < 4:
        sys.exit(__doc__)
    data, out, sigma = sys.argv[1], sys.argv[2], float(sys.argv[3])
    sigma_deg = float(sys.argv[4]) if len(sys.argv) > 4 else 2.0
    rng = random.Random(int(sys.argv[5]) if len(sys.argv) > 5 else 1)
    poses = {}
    for line in open(os.path.join(data, "poses.txt")):
        if line.strip() and not line.startswith("#"):
            v = line.split()
            poses[v[0]] = [float(x) for x in v[1:8]]
    shutil.rmtree(out, ignore_errors=True)
    for part in ("mapping", "query"):
        os.makedirs(os.path.join(out, part, "sensors", "records_data", part))
    os.makedirs(os.path.join(out, "ground_truth"))
    records = {"mapping": [], "query": []}
    trajectories, truth = [], {"mapping": [], "query": []}
    for i, name in enumerate(sorted(poses)):
        part = "query" if name in QUERIES else "mapping"
        image = "%s/%s" % (part, name)
        shutil.copy(os.path.join(data, name),
                    os.path.join(out, part, "sensors", "records_data", image))
        records[part].append("%d, phone, %s" % (i, image))
        truth[part].append("%s %s" % (image, " ".join(repr(x) for x in poses[name])))
        if part == "mapping":
            trajectories.append("%d, phone, %s" % (
                i, ", ".join(repr(x) for x in noisy(poses[name], rng, sigma, sigma_deg))))
    for part in ("mapping", "query"):
        sensors = os.path.join(out, part, "sensors")
        write(os.path.join(sensors, "sensors.txt"), ["phone, , camera, " + CAMERA])
        write(os.path.join(sensors, "records_camera.txt"), records[part])
    write(os.path.join(out, "mapping", "sensors", "trajectories.txt"), trajectories)
    for part, name in (("mapping", "database_poses.txt"), ("query", "query_poses.txt")):
        with open(os.path.join(out, "ground_truth", name), "w") as f:
            f.write("# vloc format: vloc.poses 1\n" + "\n".join(truth[part]) + "\n")


if __name__ == "__main__":
    main()
