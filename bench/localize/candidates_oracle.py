#!/usr/bin/python3
"""Headroom of indoor pose estimation: for each pose-candidates file (vloc.pose_candidates,
docs/FORMATS.md), the share of queries whose chosen pose is within each distance (at 10 deg)
beside the share for which *some* usable candidate is (the oracle of the top-k), so it is
visible how much a better choice (pose verification, vloc-verify) could add.

    candidates_oracle.py GROUND_TRUTH_POSES LABEL=CANDIDATES.jsonl [...]
"""
import json
import math
import sys


def rotation(q):
    w, x, y, z = q
    return [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]


def centre(p):
    r = rotation(p[:4])
    t = p[4:7]
    return [-sum(r[j][i] * t[j] for j in range(3)) for i in range(3)]


def errors(ref, est):
    d = math.dist(centre(ref), centre(est))
    ra, rb = rotation(ref[:4]), rotation(est[:4])
    tr = sum(ra[j][i] * rb[j][i] for i in range(3) for j in range(3))
    return d, math.degrees(math.acos(max(-1.0, min(1.0, (tr - 1) / 2))))


def main():
    truth = {}
    with open(sys.argv[1]) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            parts = line.split()
            truth[parts[0]] = [float(v) for v in parts[1:8]]
    thresholds = [0.25, 0.5, 1.0]
    print("%-12s %-8s %s" % ("method", "", "  ".join("%6.2f m" % t for t in thresholds)))
    for spec in sys.argv[2:]:
        label, path = spec.split("=", 1)
        with open(path) as f:
            records = [json.loads(line) for line in f][1:]
        chosen = [0] * len(thresholds)
        oracle = [0] * len(thresholds)
        for r in records:
            ref = truth.get(r["name"])
            if ref is None:
                continue
            if r.get("status") == "localized":
                d, a = errors(ref, r["cam_from_world"])
                for i, t in enumerate(thresholds):
                    chosen[i] += d <= t and a <= 10
            best = [False] * len(thresholds)
            for c in r["candidates"]:
                if c["status"] != "ok":
                    continue
                d, a = errors(ref, c["cam_from_world"])
                for i, t in enumerate(thresholds):
                    best[i] |= d <= t and a <= 10
            for i in range(len(thresholds)):
                oracle[i] += best[i]
        n = len(truth)
        print("%-12s %-8s %s" % (label, "chosen", "  ".join("%6.1f %%" % (100 * c / n) for c in chosen)))
        print("%-12s %-8s %s" % ("", "oracle", "  ".join("%6.1f %%" % (100 * c / n) for c in oracle)))


if __name__ == "__main__":
    main()
