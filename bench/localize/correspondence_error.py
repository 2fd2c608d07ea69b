#!/usr/bin/python3
"""How precise a matcher's 2D-3D correspondences are, against exact ground truth: the lifted
correspondences that `vloc-local-reconstruct --variant rgbd --correspondences DIR` writes
(vloc.correspondences, docs/FORMATS.md) projected into the query at its true pose. For each
LABEL: over the candidates at the query's place (at least half of their PnP inliers within
8 px of their true projection), the median distance of the PnP inliers from their true
projection, the shares within 1 and 2 px, the inliers per candidate, and — with the
candidates file — the median position and rotation error of those candidates' poses.

    correspondence_error.py DATASET LABEL=DIR[,CANDIDATES.jsonl] [...]

DATASET is the kapture dataset (its query/sensors for the intrinsics, ground_truth/
query_poses.txt for the true poses).
"""
import glob
import json
import math
import os
import statistics
import sys

from candidates_oracle import errors, rotation


def header(path, key):
    """The value of a '# key: value' header line."""
    with open(path) as f:
        for line in f:
            if not line.startswith("#"):
                break
            if line.startswith("# %s: " % key):
                return line.split(": ", 1)[1].strip()
    sys.exit("correspondence_error.py: %s has no '%s' header" % (path, key))


def read_csv(path):
    with open(path) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            yield [s.strip() for s in line.split(",")]


def query_cameras(dataset):
    """Image name -> (model, params) of the query part."""
    sensors = {}
    for p in read_csv(os.path.join(dataset, "query/sensors/sensors.txt")):
        if len(p) > 3 and p[2] == "camera":
            sensors[p[0]] = (p[3], [float(v) for v in p[6:]])
    images = {}
    for p in read_csv(os.path.join(dataset, "query/sensors/records_camera.txt")):
        if p[1] in sensors:
            images[p[2]] = sensors[p[1]]
    return images


def project(camera, pose, world):
    """hloc pixel of a world point under cam_from_world `pose` (qw qx qy qz tx ty tz)."""
    model, k = camera
    r = rotation(pose[:4])
    x = [sum(r[i][j] * world[j] for j in range(3)) + pose[4 + i] for i in range(3)]
    if x[2] <= 0:
        return None
    u, v = x[0] / x[2], x[1] / x[2]
    r2 = u * u + v * v
    if model == "SIMPLE_PINHOLE":
        fx = fy = k[0]; cx, cy = k[1], k[2]; d = 1.0
    elif model == "PINHOLE":
        fx, fy, cx, cy = k[:4]; d = 1.0
    elif model == "SIMPLE_RADIAL":
        fx = fy = k[0]; cx, cy = k[1], k[2]; d = 1 + k[3] * r2
    elif model == "RADIAL":
        fx = fy = k[0]; cx, cy = k[1], k[2]; d = 1 + k[3] * r2 + k[4] * r2 * r2
    else:
        sys.exit("correspondence_error.py: camera model %s is not supported" % model)
    return fx * u * d + cx - 0.5, fy * v * d + cy - 0.5


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    dataset = sys.argv[1]
    truth = {}
    for line in open(os.path.join(dataset, "ground_truth/query_poses.txt")):
        if line.startswith("#") or not line.strip():
            continue
        p = line.split()
        truth[p[0]] = [float(v) for v in p[1:8]]
    cameras = query_cameras(dataset)
    print("%-14s %10s %10s %8s %8s %10s %10s %10s" % (
        "matcher", "candidates", "inl/cand", "med px", "< 1 px", "< 2 px", "pose m", "pose deg"))
    for spec in sys.argv[2:]:
        label, paths = spec.split("=", 1)
        folder, _, candidates_path = paths.partition(",")
        poses = {}
        if candidates_path:
            with open(candidates_path) as f:
                for r in map(json.loads, list(f)[1:]):
                    for c in r.get("candidates", []):
                        if c.get("status") == "ok":
                            poses[(r["name"], c["image"])] = c["cam_from_world"]
        files = sorted(glob.glob(os.path.join(folder, "*.txt")))
        if not files:
            sys.exit("correspondence_error.py: no correspondence files in " + folder)
        inlier_errors, counts, pose_m, pose_deg = [], [], [], []
        for path in files:
            name = header(path, "query")
            if name not in truth or name not in cameras:
                continue
            per_image = {}
            for p in read_csv(path):
                if p[8] != "1":
                    continue
                uv = project(cameras[name], truth[name], [float(v) for v in p[5:8]])
                e = math.inf if uv is None else math.hypot(uv[0] - float(p[1]), uv[1] - float(p[2]))
                per_image.setdefault(p[0], []).append(e)
            for image, e in per_image.items():
                if sum(x <= 8 for x in e) < 0.5 * len(e):
                    continue  # another place: its inliers are not this query's points
                inlier_errors += e
                counts.append(len(e))
                if (name, image) in poses:
                    d, a = errors(truth[name], poses[(name, image)])
                    pose_m.append(d)
                    pose_deg.append(a)
        if not counts:
            print("%-14s %10d" % (label, 0))
            continue
        n = len(inlier_errors)
        print("%-14s %10d %10.0f %8.2f %7.1f%% %9.1f%% %10s %10s" % (
            label, len(counts), statistics.median(counts), statistics.median(inlier_errors),
            100 * sum(e < 1 for e in inlier_errors) / n, 100 * sum(e < 2 for e in inlier_errors) / n,
            "%.3f" % statistics.median(pose_m) if pose_m else "-",
            "%.2f" % statistics.median(pose_deg) if pose_deg else "-"))


if __name__ == "__main__":
    main()
