#!/usr/bin/env bash
# The Lund door with noisy database poses (bench/localize/lund_door.sh) over noise levels and
# seeds: one table of the position / rotation errors with the poses fixed (sfm-init) and
# adjusted under their geotags (sfm-init-gps), against the geotags' own error.
#   bash bench/localize/lund_door_sweep.sh [BUILD=build] [WORK=out/lund-door] (about 2 minutes)
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
build="${1:-$root/build}" work="${2:-$root/out/lund-door}"
printf "%-6s %-4s %-9s | %-28s | %-28s\n" sigma seed geotag_m "sfm-init: local med/max m max deg" \
  "sfm-init-gps: local med/max m max deg"
for sigma in 0.25 0.5 1.0; do
  for seed in 1 2 3; do
    lines="$(bash "$root/bench/localize/lund_door.sh" "$build" "$work/s$sigma-$seed" "$sigma" 2 "$seed")"
    noise=$(awk '$1 == "noise" {print $2}' <<<"$lines")
    row() { awk -v m="$1" '$1 == m {printf "%d/3 %s %s %s", $2, $3, $4, $5}' <<<"$lines"; }
    printf "%-6s %-4s %-9s | %-28s | %-28s\n" "$sigma" "$seed" "$noise" "$(row sfm-init)" \
      "$(row sfm-init-gps)"
  done
done
