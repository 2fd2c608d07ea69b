#!/usr/bin/python3
"""Where indoor localization loses its queries: for each shortlist (vloc.pairs: retrieval or
re-ranking), the share of queries with a database image among their first K that sees the
query's scene (thesis Sec. 4.3.2-4.3.3: pose estimation can only succeed on such an image).

A database image sees a query's reference point (ground_truth/query_points.txt: the scene point
at the centre of each cell of a 16 x 12 grid, at the true pose) when the point projects into
the image in front of the camera and the image's own depth there agrees within 5% (+2 cm), so
walls occlude. The overlap of a candidate is the share of the query's points it sees.

    indoor_overlap.py DATASET LABEL=PAIRS.txt [...] [--k 1,10,100] [--min-overlap 0.1,0.3]

Needs /usr/bin/python3 with numpy and cv2 (Debian: python3-numpy, python3-opencv) to read the
16-bit PNG depth maps vloc-synth writes (millimetres).
"""
import argparse
import collections
import os
import sys

import cv2
import numpy as np


def kapture_rows(path):
    with open(path) as f:
        for line in f:
            line = line.strip()
            if line and not line.startswith("#"):
                yield [v.strip() for v in line.split(",")]


def rotation(qw, qx, qy, qz):
    n = np.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    w, x, y, z = qw / n, qx / n, qy / n, qz / n
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def load_database(dataset):
    """name -> (R, t, K, w, h, depth path) for the mapping images with depth."""
    root = os.path.join(dataset, "mapping", "sensors")
    cameras = {}
    for row in kapture_rows(os.path.join(root, "sensors.txt")):
        if row[2] == "camera":
            model, w, h = row[3], int(row[4]), int(row[5])
            p = [float(v) for v in row[6:]]
            if model == "PINHOLE":
                fx, fy, cx, cy = p[:4]
            elif model in ("SIMPLE_PINHOLE", "SIMPLE_RADIAL"):
                fx = fy = p[0]
                cx, cy = p[1], p[2]
            else:
                raise SystemExit("indoor_overlap: camera model %s not handled" % model)
            cameras[row[0]] = (np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]]), w, h)
    rigs = collections.defaultdict(dict)
    if os.path.exists(os.path.join(root, "rigs.txt")):
        for row in kapture_rows(os.path.join(root, "rigs.txt")):
            rigs[row[0]][row[1]] = [float(v) for v in row[2:9]]
    poses = {}
    for row in kapture_rows(os.path.join(root, "trajectories.txt")):
        poses[(row[0], row[1])] = [float(v) for v in row[2:9]]
    depth = {}
    for row in kapture_rows(os.path.join(root, "records_depth.txt")):
        depth[row[0]] = os.path.join(root, "records_data", row[2])
    images = {}
    for row in kapture_rows(os.path.join(root, "records_camera.txt")):
        ts, sensor, name = row[0], row[1], row[2]
        if sensor not in cameras or ts not in depth:
            continue
        pose = poses.get((ts, sensor))
        rig_pose = None
        if pose is None:
            for rig, members in rigs.items():
                if sensor in members and (ts, rig) in poses:
                    rig_pose, pose = members[sensor], poses[(ts, rig)]
                    break
        if pose is None:
            continue
        R, t = rotation(*pose[:4]), np.array(pose[4:7])
        if rig_pose is not None:  # camera_from_world = camera_from_rig * rig_from_world
            Rc, tc = rotation(*rig_pose[:4]), np.array(rig_pose[4:7])
            R, t = Rc @ R, Rc @ t + tc
        K, w, h = cameras[sensor]
        images[name] = (R, t, K, w, h, depth[ts])
    return images


def vloc_rows(path):
    """The whitespace-separated fields of each line of a vloc text artifact (no comments)."""
    with open(path) as f:
        for line in f:
            if line.strip() and not line.startswith("#"):
                yield line.split()


def load_points(path):
    pts = collections.defaultdict(list)
    for p in vloc_rows(path):
        pts[p[0]].append([float(v) for v in p[3:6]])
    return {k: np.array(v) for k, v in pts.items()}


def load_pairs(path):
    pairs = collections.defaultdict(list)
    for p in vloc_rows(path):
        pairs[p[0]].append(p[1])
    return pairs


class Overlap:
    def __init__(self, images):
        self.images = images
        self.depth_cache = collections.OrderedDict()

    def depth(self, path):
        d = self.depth_cache.get(path)
        if d is None:
            raw = cv2.imread(path, cv2.IMREAD_UNCHANGED)
            if raw is None:
                raise SystemExit("indoor_overlap: cannot read depth %s" % path)
            d = raw.astype(np.float64) * 0.001
            self.depth_cache[path] = d
            if len(self.depth_cache) > 256:
                self.depth_cache.popitem(last=False)
        return d

    def __call__(self, name, points):
        db = self.images.get(name)
        if db is None or len(points) == 0:
            return 0.0
        R, t, K, w, h, dpath = db
        xc = points @ R.T + t
        z = xc[:, 2]
        front = z > 1e-3
        uv = (xc[front] @ K.T)
        u, v = uv[:, 0] / uv[:, 2], uv[:, 1] / uv[:, 2]
        inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
        if not inside.any():
            return 0.0
        d = self.depth(dpath)
        ui, vi = u[inside].astype(int), v[inside].astype(int)
        zz = z[front][inside]
        dd = d[vi, ui]
        seen = (dd > 0) & (np.abs(dd - zz) <= 0.05 * zz + 0.02)
        return float(seen.sum()) / len(points)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dataset")
    ap.add_argument("shortlists", nargs="+", metavar="LABEL=PAIRS")
    ap.add_argument("--k", default="1,10,100")
    ap.add_argument("--min-overlap", default="0.1,0.3")
    a = ap.parse_args()
    ks = [int(v) for v in a.k.split(",")]
    mins = [float(v) for v in a.min_overlap.split(",")]
    images = load_database(a.dataset)
    points = load_points(os.path.join(a.dataset, "ground_truth", "query_points.txt"))
    overlap = Overlap(images)
    print("share of the %d queries with a database image among the first K that sees >= x of"
          " the query's scene points" % len(points))
    header = "%-20s" % "shortlist" + "".join(
        "  K=%-3d >=%-4.0f%%" % (k, 100 * m) for k in ks for m in mins)
    print(header)
    for spec in a.shortlists:
        label, path = spec.split("=", 1)
        pairs = load_pairs(path)
        best = {k: [] for k in ks}
        for q, pts in sorted(points.items()):
            scores = [overlap(db, pts) for db in pairs.get(q, [])[:max(ks)]]
            for k in ks:
                best[k].append(max(scores[:k], default=0.0))
        row = "%-20s" % label
        for k in ks:
            for m in mins:
                row += "  %13.1f" % (100.0 * np.mean(np.array(best[k]) >= m))
        print(row)
    sys.stdout.flush()


if __name__ == "__main__":
    main()
