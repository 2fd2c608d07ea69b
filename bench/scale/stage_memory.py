#!/usr/bin/python3
"""Peak memory and time of every stage of one or more benchmark runs, side by side, as the
database grows (docs/SCALE.md, "Every stage as the city grows").

    bench/scale/stage_memory.py RUN [RUN ...] [--markdown]

RUN is a run folder (out/<dataset>-<config>) of any pipeline, local or Slurm. The numbers come
from the stages' own provenance sidecars (<output>.prov.json: peak resident memory, wall and
CPU time), the dataset's size from RUN/dataset.json, and the generation from the dataset's
synth.prov.json when vloc-synth made it. A stage run as shards (SHARDS > 1) shows its largest
shard's peak and the sum of the shards' wall times, with the shard count. For each stage the
last column is the peak's growth per database image between the smallest and the largest run,
and the stage whose peak grows most is named at the end. Exits 1 when a folder has no sidecars.
"""
import json
import os
import re
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "../../scripts"))
from tables import print_table  # noqa: E402

SHARD = re.compile(r"\.shard-\d+-of-(\d+)")


def database_images(run):
    try:
        with open(os.path.join(run, "dataset.json"), encoding="utf-8") as f:
            info = json.load(f)
        return int(info["mapping"]["counts"]["images"]), info.get("dataset", "")
    except (OSError, KeyError, ValueError, TypeError):
        return None, ""


def sidecars(run, dataset):
    found = []
    for folder, dirs, files in os.walk(run):
        dirs[:] = [d for d in dirs if d != "slurm"]
        for name in files:
            if name.endswith(".prov.json"):
                found.append((os.path.relpath(os.path.join(folder, name), run), os.path.join(folder, name)))
    if dataset and os.path.isfile(os.path.join(dataset, "synth.prov.json")):
        found.append(("synth", os.path.join(dataset, "synth.prov.json")))
    return found


def stage_rows(run, dataset):
    """{stage label: {peak, wall, cpu, shards}} of one run."""
    rows = {}
    seen = set()  # a stage writing several outputs leaves the same sidecar beside each
    for rel, path in sorted(sidecars(run, dataset)):
        try:
            with open(path, encoding="utf-8") as f:
                p = json.load(f)
        except (OSError, ValueError):
            print(f"stage_memory.py: warning: {path}: unreadable, skipped", file=sys.stderr)
            continue
        key = (p.get("started_at"), p.get("tool"), json.dumps(p.get("outputs")))
        if key in seen:
            continue
        seen.add(key)
        output = rel[:-len(".prov.json")] if rel.endswith(".prov.json") else rel
        outputs = p.get("outputs") or []
        if rel != "synth" and outputs and isinstance(outputs[0], str):
            first = os.path.relpath(os.path.abspath(outputs[0]), os.path.abspath(run))
            if not first.startswith(".."):
                output = first  # the stage's first output names it (rerank.txt, not .nn.txt)
        shards = 1
        m = SHARD.search(output)
        if m:
            shards = int(m.group(1))
            output = SHARD.sub("", output)
        label = f"{p.get('tool', '?')} {output}"
        row = rows.setdefault(label, {"peak": 0, "wall": 0.0, "cpu": 0.0, "shards": 0})
        # The stage or the largest process it ran (COLMAP), as vloc-evaluate's timing table.
        row["peak"] = max(row["peak"], int(p.get("peak_rss_bytes", 0)),
                          int(p.get("children_peak_rss_bytes", 0)))
        row["wall"] += float(p.get("wall_seconds", 0.0))
        row["cpu"] += float(p.get("cpu_seconds", 0.0)) + float(p.get("children_cpu_seconds", 0.0))
        row["shards"] = max(row["shards"], shards)
    return rows


def main(argv):
    runs = [a for a in argv[1:] if not a.startswith("--")]
    if not runs or "-h" in argv or "--help" in argv:
        print(__doc__.strip())
        return 0 if runs else 2
    columns = []
    for run in runs:
        images, dataset = database_images(run)
        rows = stage_rows(run, dataset)
        if not rows:
            print(f"stage_memory.py: error: {run}: no provenance sidecars (not a run folder?)",
                  file=sys.stderr)
            return 1
        columns.append((os.path.basename(os.path.normpath(run)), images, rows))
    columns.sort(key=lambda c: c[1] or 0)
    labels = sorted({label for _, _, rows in columns for label in rows})
    header = ["stage"] + [f"{name} ({images or '?'} images): peak MB / wall s" for name, images, _ in columns]
    growth_ok = len(columns) >= 2 and all(c[1] for c in (columns[0], columns[-1])) \
        and columns[-1][1] > columns[0][1]
    if growth_ok:
        header.append("peak growth, KB per image")
    table = []
    worst = None
    for label in labels:
        row = [label]
        for _, _, rows in columns:
            r = rows.get(label)
            if r is None:
                row.append("-")
            else:
                shards = f" ({r['shards']} shards)" if r["shards"] > 1 else ""
                row.append(f"{r['peak'] / 2**20:.0f} / {r['wall']:.1f}{shards}")
        if growth_ok:
            a, b = columns[0][2].get(label), columns[-1][2].get(label)
            if a and b:
                per_image = (b["peak"] - a["peak"]) / 1024 / (columns[-1][1] - columns[0][1])
                row.append(f"{per_image:.1f}")
                if worst is None or per_image > worst[1]:
                    worst = (label, per_image)
            else:
                row.append("-")
        table.append(row)
    print_table(header, table, "--markdown" in argv)
    if worst:
        print(f"\ngrows worst: {worst[0]} ({worst[1]:.1f} KB of peak per database image)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
