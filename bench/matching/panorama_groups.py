#!/usr/bin/python3
"""Panorama matching precision per group of panoramas: the mean over the panoramas of each
group (thesis Fig. 2.4a averages over its pairs) of precision and correct matches, per method
and rotation angle, from the panoramas.csv that `bench_matching panoramas` writes. Also the
lowest single panorama per method, so that a mean above a target is not mistaken for every
panorama above it.

    panorama_groups.py PANORAMAS.csv [FIRST-LAST ...]     (panorama indices, e.g. 0-3 4-7;
                                                          none: all panoramas as one group)
"""
import csv
import re
import sys


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__.strip())
    with open(sys.argv[1]) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        sys.exit("panorama_groups.py: %s has no rows" % sys.argv[1])
    index = {}
    for r in rows:
        m = re.search(r"pair(\d+)_", r["image"])
        if not m:
            sys.exit("panorama_groups.py: unexpected image name %r" % r["image"])
        index[r["image"]] = int(m.group(1))
    groups = []
    for spec in sys.argv[2:] or ["%d-%d" % (min(index.values()), max(index.values()))]:
        m = re.fullmatch(r"(\d+)-(\d+)", spec)
        if not m or int(m.group(1)) > int(m.group(2)):
            sys.exit("panorama_groups.py: group %r: expected FIRST-LAST, e.g. 4-7" % spec)
        first, last = int(m.group(1)), int(m.group(2))
        if not any(first <= i <= last for i in index.values()):
            sys.exit("panorama_groups.py: group %s: no panorama of %s in it" % (spec, sys.argv[1]))
        groups.append((spec, first, last))
    methods = list(dict.fromkeys(r["method"] for r in rows))
    angles = sorted({int(r["angle_deg"]) for r in rows})
    for spec, first, last in groups:
        print("panoramas %s: precision %% (correct matches), mean over the panoramas" % spec)
        print("%-6s" % "angle" + "".join("%22s" % m for m in methods))
        for a in angles:
            cells = []
            for m in methods:
                rs = [r for r in rows if r["method"] == m and int(r["angle_deg"]) == a and
                      first <= index[r["image"]] <= last]
                if not rs:
                    cells.append("%22s" % "-")
                    continue
                prec = sum(float(r["precision"]) for r in rs) / len(rs)
                correct = sum(int(r["correct"]) for r in rs) / len(rs)
                cells.append("%22s" % ("%.1f%% (%d)" % (prec, correct)))
            print("%-6d" % a + "".join(cells))
        for m in methods:
            rs = [r for r in rows if r["method"] == m and first <= index[r["image"]] <= last]
            worst = min(rs, key=lambda r: float(r["precision"]))
            print("  %s: lowest single panorama %s at %s deg, %.1f%%" %
                  (m, worst["image"], worst["angle_deg"], float(worst["precision"])))
        print()


if __name__ == "__main__":
    try:
        main()
    except (OSError, KeyError, ValueError) as e:
        sys.exit("panorama_groups.py: %s is not a bench_matching panoramas CSV: %s: %s" %
                 (sys.argv[1], type(e).__name__, e))
