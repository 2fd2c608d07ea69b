#!/usr/bin/env bash
# The library's layering (docs/ARCHITECTURE.md): a file in common/<A>/ includes headers of
# common/<B>/ only if target vloc_<A> depends on vloc_<B> (directly or through others, as
# declared in common/<A>/CMakeLists.txt), and nothing in common/ includes a stage.
source "$(dirname "$0")/lib.sh"
SRC="$(cd "$(dirname "$0")/../.." && pwd)"
CHECKS=$((CHECKS + 1))
report=$(/usr/bin/python3 - "$SRC" <<'PY'
import os, re, sys
src = sys.argv[1]
common = os.path.join(src, "common")
deps = {}
for d in sorted(os.listdir(common)):
    cm = os.path.join(common, d, "CMakeLists.txt")
    if not os.path.isfile(cm):
        continue
    text = open(cm).read()
    m = re.search(r"vloc_library\(vloc_%s\b(.*?)\)" % d, text, re.S)
    deps[d] = set(re.findall(r"\bvloc_(\w+)", m.group(1))) - {d} if m else set()
def closure(d, seen=None):
    seen = set() if seen is None else seen
    for e in deps.get(d, ()):
        if e not in seen:
            seen.add(e)
            closure(e, seen)
    return seen
bad = []
for d in deps:
    allowed = closure(d) | {d}
    for root, _, files in os.walk(os.path.join(common, d)):
        for f in files:
            if not f.endswith((".h", ".cc")) or f.endswith("_test.cc"):
                continue
            path = os.path.join(root, f)
            for n, line in enumerate(open(path), 1):
                m = re.match(r'#include "(common|stages)/(\w+)/', line)
                if not m:
                    continue
                if m.group(1) == "stages" or m.group(2) not in allowed:
                    bad.append("%s:%d includes %s/%s/ (vloc_%s depends on: %s)" % (
                        os.path.relpath(path, src), n, m.group(1), m.group(2), d,
                        ", ".join(sorted(closure(d))) or "nothing"))
print("\n".join(bad))
PY
)
[[ -z "$report" ]] || fail "layering: $report"
finish
