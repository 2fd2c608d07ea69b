#!/usr/bin/python3
"""Per method of a vloc-evaluate errors.csv on a Lund door dataset with noisy database poses
(tests/support/make_lund_door_dataset.py): queries through a local model (the method's
vloc.local_models file beside its poses), median and largest position error, largest rotation
error; then the median centre error of the database geotags themselves.

  lund_door_errors.py DATASET ERRORS.csv METHOD=MODELS.jsonl ...

Prints one line per method: METHOD LOCAL MEDIAN_M MAX_M MAX_DEG, then: noise MEDIAN_M.
"""
import csv
import json
import math
import os
import statistics
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tests",
                                "support"))
from make_lund_door_dataset import qmul  # noqa: E402


def centre(p):
    """cam_from_world (qw qx qy qz tx ty tz) -> the camera centre, -R^T t."""
    v = qmul(qmul((p[0], -p[1], -p[2], -p[3]), (0.0,) + tuple(p[4:7])), tuple(p[0:4]))
    return [-x for x in v[1:]]


def rows(path, sep=None):
    with open(path) as f:
        return [[x.strip() for x in line.split(sep)] for line in f
                if line.strip() and not line.startswith("#")]


def main():
    if len(sys.argv) < 4:
        sys.exit(__doc__)
    data, errors = sys.argv[1], sys.argv[2]
    truth = {r[0]: [float(x) for x in r[1:8]]
             for r in rows(data + "/ground_truth/database_poses.txt")}
    names = {r[0]: r[2] for r in rows(data + "/mapping/sensors/records_camera.txt", ",")}
    tagged = {names[r[0]]: [float(x) for x in r[2:9]]
              for r in rows(data + "/mapping/sensors/trajectories.txt", ",")}
    noise = statistics.median(math.dist(centre(tagged[n]), centre(truth[n])) for n in truth)
    table = list(csv.DictReader(open(errors)))
    for arg in sys.argv[3:]:
        method, models = arg.split("=", 1)
        local = sum(json.loads(line).get("status") == "registered" for line in open(models))
        e = [float(r["position_m"]) for r in table if r["method"] == method]
        a = [float(r["rotation_deg"]) for r in table if r["method"] == method]
        if not e:
            sys.exit("no errors of method %s in %s" % (method, errors))
        print("%s %d %.4f %.4f %.4f" % (method, local, statistics.median(e), max(e), max(a)))
    print("noise %.4f" % noise)


if __name__ == "__main__":
    main()
