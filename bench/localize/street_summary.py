#!/usr/bin/python3
"""The street-capture targets (docs/OUTDOOR.md, "Street captures"): per method, the share of
queries whose pose came from a local model (not the SR fallback: the details' source), the
median 2D position error over all queries and over those, the share from a local model and
within 25 m of the truth (the right place: a local model at a wrong place retrieval gave can
register too; 25 m is the selection radius around the anchor), and the recall at 5 m / 5 deg
(2D);
the local-model share again for queries viewed alike by a database photo (one within 10 m looks
within 30 deg of their direction) and for those looking across the street; against the
database GPS noise (the 2D distance between each database photo's geotagged pose,
mapping/sensors/trajectories.txt, and its true pose, ground_truth/database_poses.txt).

  street_summary.py DATASET LABEL=POSES[:DETAILS] ... [MODELS.jsonl ...]
      (DETAILS default: <POSES stem>.details.jsonl)

For each local-models file (vloc.local_models, model frame), the shape of the models: the RMS
distance of their database camera centres from the true ones after the best similarity
(Umeyama), models within 1 m counted as right — a model folded by forward motion or wrong
matches can still geo-register.
"""
import json
import math
import os
import statistics
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "georegister"))
from up_vector import centre, read_poses, rotation, rotation_error_deg  # noqa: E402


def database_noise(dataset):
    truth = read_poses(os.path.join(dataset, "ground_truth", "database_poses.txt"))
    sensors = os.path.join(dataset, "mapping", "sensors")
    path_of = {}
    for line in open(os.path.join(sensors, "records_camera.txt")):
        if line.startswith("#") or not line.strip():
            continue
        t, _, path = [v.strip() for v in line.split(",")]
        path_of[t] = path
    errors = []
    for line in open(os.path.join(sensors, "trajectories.txt")):
        if line.startswith("#") or not line.strip():
            continue
        v = [x.strip() for x in line.split(",")]
        name = path_of.get(v[0])
        if name in truth:
            tagged = centre([float(x) for x in v[2:9]])
            true = centre(truth[name])
            errors.append(math.hypot(tagged[0] - true[0], tagged[1] - true[1]))
    return errors


def viewed_alike(dataset, reference, radius_m=10.0, max_angle_deg=30.0):
    """The queries that a database photo within radius_m (2D) sees within max_angle_deg of their
    viewing direction (true poses): the rest look across the street, where the database photos,
    all looking ahead, see the facades only at grazing angles."""
    truth = read_poses(os.path.join(dataset, "ground_truth", "database_poses.txt"))
    cams = [(centre(p), rotation(p[:4])[2]) for p in truth.values()]
    alike = set()
    for name, pose in reference.items():
        c, axis = centre(pose), rotation(pose[:4])[2]
        for dc, daxis in cams:
            if math.hypot(dc[0] - c[0], dc[1] - c[1]) <= radius_m and sum(
                    a * b for a, b in zip(axis, daxis)) >= math.cos(math.radians(max_angle_deg)):
                alike.add(name)
                break
    return alike


def model_shapes(dataset, path):
    import numpy as np
    truth = read_poses(os.path.join(dataset, "ground_truth", "database_poses.txt"))
    rms = []
    for line in open(path):
        if line.startswith("#") or not line.strip():
            continue
        m = json.loads(line)
        cams = [c for c in m.get("database", []) if c["image"] in truth]
        if m.get("status") != "registered" or m.get("frame") == "world" or len(cams) < 3:
            continue
        src = np.array([centre(c["cam_from_frame"]) for c in cams])
        dst = np.array([centre(truth[c["image"]]) for c in cams])
        ms, md = src.mean(0), dst.mean(0)
        u, sv, vt = np.linalg.svd((dst - md).T @ (src - ms) / len(src))
        d = np.eye(3)
        if np.linalg.det(u) * np.linalg.det(vt) < 0:
            d[2, 2] = -1
        r = u @ d @ vt
        scale = np.trace(np.diag(sv) @ d) / ((src - ms) ** 2).sum() * len(src)
        residual = dst - (scale * (r @ (src - ms).T).T + md)
        rms.append(float(np.sqrt((residual ** 2).sum(1).mean())))
    if rms:
        good = sum(e < 1 for e in rms)
        print(f"{os.path.basename(path)}: {good} of {len(rms)} registered models (>= 3 database "
              f"images) within 1 m RMS of the true camera layout; median {statistics.median(rms):.2f} m")


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    models = [a for a in sys.argv[2:] if a.endswith(".jsonl") and "=" not in a]
    sys.argv = [a for a in sys.argv if a not in models]
    dataset = sys.argv[1]
    noise = database_noise(dataset)
    if not noise:
        sys.exit(f"{dataset}: no ground_truth/database_poses.txt (exact database geotags?)")
    reference = read_poses(os.path.join(dataset, "ground_truth", "query_poses.txt"))
    print(f"database GPS noise (2D, {len(noise)} photos): median {statistics.median(noise):.2f} m")
    alike = viewed_alike(dataset, reference)
    print(f"{'method':<28} {'local model':>11} {'< 25 m':>7} {'median 2D m':>11} {'(local) m':>9}"
          f" {'5 m, 5 deg':>10}"
          f"  local model: {len(alike)} along / {len(reference) - len(alike)} across")
    for arg in sys.argv[2:]:
        label, spec = arg.split("=", 1)
        poses_path, _, details_path = spec.partition(":")
        if not details_path:
            details_path = os.path.splitext(poses_path)[0] + ".details.jsonl"
        poses = read_poses(poses_path)
        source = {}
        for line in open(details_path):
            if line.startswith("#") or not line.strip():
                continue
            d = json.loads(line)
            if "name" in d:
                source[d["name"]] = d.get("source", "")
        errors, local_errors, hits, local_alike = [], [], 0, 0
        for name, ref in reference.items():
            if name not in poses:
                errors.append(math.inf)
                continue
            c, r = centre(poses[name]), centre(ref)
            e = math.hypot(c[0] - r[0], c[1] - r[1])
            errors.append(e)
            if source.get(name) == "local_model":
                local_errors.append(e)
                local_alike += name in alike
            hits += e < 5 and rotation_error_deg(poses[name], ref) < 5
        n = len(reference)
        local = statistics.median(local_errors) if local_errors else math.nan
        right = sum(e < 25 for e in local_errors)
        print(f"{label:<28} {100 * len(local_errors) / n:>10.1f}% {100 * right / n:>6.1f}%"
              f" {statistics.median(errors):>11.2f}"
              f" {local:>9.2f} {100 * hits / n:>9.1f}%  {local_alike:>4} / {len(alike)}"
              f" {len(local_errors) - local_alike:>4} / {n - len(alike)}")
    for path in models:
        model_shapes(dataset, path)


if __name__ == "__main__":
    main()
