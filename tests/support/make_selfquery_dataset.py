#!/usr/bin/env python3
"""Copies a vloc-synth building dataset and replaces its queries by N database images at their
own poses: the easy case of indoor localization, where a correct pipeline must recover the
pose to within millimetres (tests/cli/indoor_cli_test.sh). The images are textured views: the
N largest JPEG files (file size grows with texture), one per scan position.

    make_selfquery_dataset.py SRC DST [N=6]

Standard library only; reads kapture 1.1 text files as vloc-synth writes them.
"""
import os
import shutil
import sys


def rows(path):
    with open(path) as f:
        return [[x.strip() for x in line.split(",")] for line in f
                if line.strip() and not line.startswith("#")]


def main():
    src, dst = sys.argv[1], sys.argv[2]
    n = int(sys.argv[3]) if len(sys.argv) > 3 else 6
    shutil.rmtree(dst, ignore_errors=True)
    shutil.copytree(src, dst)
    m = os.path.join(dst, "mapping", "sensors")
    q = os.path.join(dst, "query", "sensors")
    trajectories = {int(r[0]): r[2:] for r in rows(os.path.join(m, "trajectories.txt"))}
    images = [(int(r[0]), r[2]) for r in rows(os.path.join(m, "records_camera.txt"))]
    by_size = sorted(images, key=lambda im: (-os.path.getsize(
        os.path.join(m, "records_data", im[1])), im[1]))
    chosen, scans = [], set()
    for timestamp, path in by_size:
        scan = tuple(trajectories[timestamp][4:7])  # rig position
        if scan in scans:
            continue
        scans.add(scan)
        chosen.append((timestamp, path))
        if len(chosen) == n:
            break
    camera = next(r for r in rows(os.path.join(m, "sensors.txt")) if r[2] == "camera")
    shutil.rmtree(os.path.join(q, "records_data"))
    os.makedirs(os.path.join(q, "records_data", "query"))
    for name in ("records_gnss.txt", "trajectories.txt", "rigs.txt"):
        if os.path.exists(os.path.join(q, name)):
            os.remove(os.path.join(q, name))
    header = "# kapture format: 1.1\n"
    with open(os.path.join(q, "sensors.txt"), "w") as f:
        f.write(header + ", ".join(["phone", ""] + camera[2:]) + "\n")
    records, poses = [], []
    for i, (timestamp, path) in enumerate(chosen):
        name = "query/s%d.jpg" % i
        shutil.copy(os.path.join(m, "records_data", path), os.path.join(q, "records_data", name))
        records.append("%d, phone, %s" % (i, name))
        poses.append("%s %s" % (name, " ".join(trajectories[timestamp])))
    with open(os.path.join(q, "records_camera.txt"), "w") as f:
        f.write(header + "\n".join(records) + "\n")
    with open(os.path.join(dst, "ground_truth", "query_poses.txt"), "w") as f:
        f.write("# vloc format: vloc.poses 1\n" + "\n".join(poses) + "\n")


if __name__ == "__main__":
    main()
