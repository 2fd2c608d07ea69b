#!/usr/bin/python3
"""Where the panorama benchmark's misses are (docs/MATCHING.md): reads the matches.csv that
`bench_matching panoramas --match-errors` writes and prints, per method and band of keypoint
scale (the larger of the two keypoints'), the matches, the shares within the threshold, within 3x
of it and beyond, and the signed residual in the first panorama's pixels (b's keypoint carried
into a by the true rotation, minus a's) over the matches within 3x: its mean is the bias a wrong
pixel convention or offset correction would leave, its spread the localization noise.

  match_errors.py MATCHES.CSV [--threshold-deg 0.1] [--angle A]
"""
import argparse
import csv
import math
import sys

BANDS = [(0, 1.5), (1.5, 2.5), (2.5, 4), (4, 8), (8, math.inf)]


def band_name(lo, hi):
    return f"< {hi:g}" if lo == 0 else (f">= {lo:g}" if hi == math.inf else f"{lo:g}-{hi:g}")


def mean_std(values):
    if not values:
        return float("nan"), float("nan")
    m = sum(values) / len(values)
    return m, math.sqrt(sum((v - m) ** 2 for v in values) / len(values))


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("matches")
    p.add_argument("--threshold-deg", type=float, default=0.1)
    p.add_argument("--angle", type=float, help="only the pairs rotated by this angle")
    a = p.parse_args()
    rows = {}
    with open(a.matches) as f:
        reader = csv.DictReader(f)
        need = {"method", "angle_deg", "scale_a", "scale_b", "error_deg"}
        if not need <= set(reader.fieldnames or []):
            sys.exit(f"{a.matches}: not a bench_matching matches.csv (columns {sorted(need)})")
        signed = {"dx_px", "dy_px"} <= set(reader.fieldnames)
        for r in reader:
            if a.angle is not None and float(r["angle_deg"]) != a.angle:
                continue
            rows.setdefault(r["method"], []).append(r)
    if not rows:
        sys.exit(f"{a.matches}: no matches" + (f" at {a.angle:g} deg" if a.angle else ""))
    t = a.threshold_deg
    print(f"{'method':<8} {'scale px':>9} {'matches':>8} {'< %g deg' % t:>10} "
          f"{'< %g deg' % (3 * t):>10} {'beyond':>8}" +
          (f" {'dx mean':>8} {'dy mean':>8} {'dx std':>7} {'dy std':>7}" if signed else ""))
    for method, rs in rows.items():
        for lo, hi in BANDS + [(0, math.inf)]:
            sel = [r for r in rs if lo <= max(float(r["scale_a"]), float(r["scale_b"])) < hi]
            if not sel:
                continue
            e = [float(r["error_deg"]) for r in sel]
            n = len(e)
            near = sum(v < t for v in e)
            near3 = sum(t <= v < 3 * t for v in e)
            line = (f"{method:<8} {'all' if (lo, hi) == (0, math.inf) else band_name(lo, hi):>9} "
                    f"{n:>8} {100 * near / n:>9.1f}% {100 * near3 / n:>9.1f}% "
                    f"{100 * (n - near - near3) / n:>7.1f}%")
            if signed:
                ok = [r for r in sel if float(r["error_deg"]) < 3 * t]
                mx, sx = mean_std([float(r["dx_px"]) for r in ok])
                my, sy = mean_std([float(r["dy_px"]) for r in ok])
                line += f" {mx:>8.3f} {my:>8.3f} {sx:>7.3f} {sy:>7.3f}"
            print(line)


if __name__ == "__main__":
    main()
