#!/usr/bin/python3
"""Compare two run folders artifact by artifact: the check that a change which claims to keep
the outputs (a refactor) keeps them.

    /usr/bin/python3 scripts/compare_runs.py out/city-tiny-tiny /tmp/other/city-tiny-tiny

Every file of the first folder but provenance sidecars (*.prov.json: times, hosts) and the
report folder (its timing table) must exist in the second with the same bytes. JSON-lines files
that differ are compared record by record without their timing fields ("seconds", "*_seconds")
and workspace paths. Prints the files that differ; exits 1 if any does.
"""
import json
import os
import sys


def without_timings(value):
    if isinstance(value, dict):
        return {k: without_timings(v) for k, v in value.items()
                if k != 'seconds' and not k.endswith('_seconds') and k != 'workspace'}
    if isinstance(value, list):
        return [without_timings(v) for v in value]
    return value


def same_records(a, b):
    lines_a, lines_b = a.decode().splitlines(), b.decode().splitlines()
    return len(lines_a) == len(lines_b) and all(
        x == y or without_timings(json.loads(x)) == without_timings(json.loads(y))
        for x, y in zip(lines_a, lines_b))


def main(first, second):
    compared = differ = 0
    for root, _, files in os.walk(first):
        if os.sep + 'report' in root:
            continue
        for name in sorted(files):
            if name.endswith('.prov.json'):
                continue
            path = os.path.join(root, name)
            rel = os.path.relpath(path, first)
            other = os.path.join(second, rel)
            compared += 1
            if not os.path.exists(other):
                print('missing', rel)
                differ += 1
                continue
            a, b = open(path, 'rb').read(), open(other, 'rb').read()
            if a == b or (name.endswith('.jsonl') and same_records(a, b)):
                continue
            print('differs', rel)
            differ += 1
    print(f'{compared} files compared, {differ} differ (timings excluded)')
    return 1 if differ else 0


if __name__ == '__main__':
    if len(sys.argv) != 3:
        sys.exit('usage: compare_runs.py RUN_A RUN_B')
    sys.exit(main(sys.argv[1], sys.argv[2]))
