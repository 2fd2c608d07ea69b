#!/usr/bin/python3
"""Wall time, CPU time and peak memory of every step of a Slurm run (docs/CLUSTER.md).

    scripts/slurm/steps.py RUN [--markdown]

RUN is the run folder (out/<dataset>-<config>). Each task of a job that scripts/slurm/submit.sh
wrote leaves one record in RUN/slurm/steps/ (start and end time, exit status, and what
/usr/bin/time measured of its make process and everything it ran). Prints one row per step, in
the order of the run: tasks that ran (failed ones counted apart), the span from the first start
to the last end, the sum and the longest of the task wall times, CPU time, and the largest peak
resident memory of one task. A task that was resubmitted counts every time it ran. Exits 1 when
the folder has no records.
"""
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from tables import print_table  # noqa: E402

ORDER = ["generate", "train", "extract", "merge-extract", "retrieve", "shard-rerank",
         "merge-rerank", "shard-triangulate", "merge-triangulate", "shard-local-reconstruct",
         "merge-local-reconstruct", "finish"]


def read_records(folder):
    records = []
    for name in sorted(os.listdir(folder)):
        if not name.endswith(".txt"):
            continue
        fields = {}
        with open(os.path.join(folder, name), encoding="utf-8", errors="replace") as f:
            for token in f.read().split():
                key, sep, value = token.partition("=")
                if sep:
                    fields[key] = value
        try:
            records.append({
                "step": fields["step"], "task": fields.get("task", "x"),
                "start": float(fields["start"]), "end": float(fields["end"]),
                "rc": int(fields.get("rc", "1")),
                "wall": float(fields["wall"]) if "wall" in fields else
                float(fields["end"]) - float(fields["start"]),
                "cpu": float(fields.get("user", "nan")) + float(fields.get("sys", "nan")),
                "rss_mb": float(fields.get("max_rss_kb", "nan")) / 1024.0,
            })
        except (KeyError, ValueError):
            print(f"steps.py: warning: {name}: not a step record, skipped", file=sys.stderr)
    return records


def hms(seconds):
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


def main(argv):
    if len(argv) < 2 or argv[1] in ("-h", "--help"):
        print(__doc__.strip())
        return 0 if len(argv) >= 2 else 2
    folder = os.path.join(argv[1], "slurm", "steps")
    if not os.path.isdir(folder):
        print(f"steps.py: error: {folder} not found (not a run submitted by submit.sh)",
              file=sys.stderr)
        return 1
    records = read_records(folder)
    if not records:
        print(f"steps.py: error: no step records in {folder}", file=sys.stderr)
        return 1
    steps = sorted({r["step"] for r in records},
                   key=lambda s: (ORDER.index(s) if s in ORDER else len(ORDER), s))
    header = ["step", "tasks", "failed", "span", "task wall sum", "longest task", "CPU h",
              "CPU / wall", "peak MB (one task)"]
    rows = []
    for step in steps:
        rs = [r for r in records if r["step"] == step]
        wall = sum(r["wall"] for r in rs)
        cpu = sum(r["cpu"] for r in rs)
        rows.append([step, str(len(rs)), str(sum(r["rc"] != 0 for r in rs)),
                     hms(max(r["end"] for r in rs) - min(r["start"] for r in rs)), hms(wall),
                     hms(max(r["wall"] for r in rs)), f"{cpu / 3600:.2f}",
                     f"{cpu / wall:.2f}" if wall > 0 else "-",
                     f"{max(r['rss_mb'] for r in rs):.0f}"])
    total_wall = sum(r["wall"] for r in records)
    total_cpu = sum(r["cpu"] for r in records)
    rows.append(["all", str(len(records)), str(sum(r["rc"] != 0 for r in records)),
                 hms(max(r["end"] for r in records) - min(r["start"] for r in records)),
                 hms(total_wall), hms(max(r["wall"] for r in records)),
                 f"{total_cpu / 3600:.2f}", f"{total_cpu / total_wall:.2f}" if total_wall else "-",
                 f"{max(r['rss_mb'] for r in records):.0f}"])
    print_table(header, rows, "--markdown" in argv)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
