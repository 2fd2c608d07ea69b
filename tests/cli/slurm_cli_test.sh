#!/usr/bin/env bash
# The benchmark on a real one-node Slurm (scripts/slurm/local-cluster.sh starts munged,
# slurmctld and slurmd from Debian's packages; stopped by PID at the end): job arrays over
# SHARDS=3 chained with --dependency=afterok give the local make run's results byte for byte;
# a shard removed afterwards is resubmitted alone and the finish step reproduces the result.
source "$(dirname "$0")/lib.sh"
SRC="$(cd "$(dirname "$0")/../.." && pwd)"
if [[ "$(id -u)" != 0 ]] || ! command -v sbatch >/dev/null; then
  echo "needs root and slurm-wlm + munge (scripts/packages.txt): skipped"
  exit 77
fi
CLUSTER="$WORK/slurm"
# Stop the daemons however the test ends (ctest's timeout sends TERM).
trap '"$SRC/scripts/slurm/local-cluster.sh" stop "$CLUSTER"; rm -rf "$WORK"' EXIT
trap 'exit 143' TERM INT
expect_exit 0 "$SRC/scripts/slurm/local-cluster.sh" start "$CLUSTER"
export SLURM_CONF="$CLUSTER/slurm.conf"
VARS=(NOBUILD=1 BUILD="$BUILD_DIR" CONFIG=tiny DATA="$WORK/data" DATASET="$WORK/data/city-tiny"
      PIPELINES="outdoor outdoor-sfm-init")

# Local reference run (it also generates the dataset both runs read).
expect_exit 0 make --no-print-directory -C "$SRC" -f Makefile.eval "${VARS[@]}" OUT="$WORK/local"
LOCAL="$WORK/local/city-tiny-tiny"

# The same benchmark as prepare -> array of 3 shards -> finish.
expect_exit 0 "$SRC/scripts/slurm/submit.sh" --wait "${VARS[@]}" OUT="$WORK/cluster" SHARDS=3
expect_contains "$OUT" "rerank shards" "an array job over the rerank shards"
expect_contains "$OUT" "local-reconstruct shards" "an array job over the local-reconstruct shards"
CL="$WORK/cluster/city-tiny-tiny"
for f in densevlad/rerank.txt densevlad/rerank.nn.txt densevlad/rerank.sr.txt report/errors.csv \
         report/table.md densevlad/lr-sfm-init.5dof.txt; do
  CHECKS=$((CHECKS + 1)); cmp -s "$CL/$f" "$LOCAL/$f" || fail "Slurm $f differs from the local run"
done
for k in 0 1 2; do
  CHECKS=$((CHECKS + 1)); [[ -f "$CL/densevlad/rerank.shard-$k-of-3.txt" ]] || fail "shard $k output"
  CHECKS=$((CHECKS + 1)); ls "$CL"/slurm/shard-*_"$k".log >/dev/null 2>&1 || fail "array task $k log"
done

# Resubmit one array task alone (as after a failure), then the finish step.
rm -f "$CL"/densevlad/rerank.shard-1-of-3.* "$CL"/densevlad/rerank.{txt,nn.txt,sr.txt,details.jsonl,matches.h5} \
  "$CL"/densevlad/lr-* "$CL"/report/evaluation.json
expect_exit 0 sbatch --parsable --wait --array=1 "$CL/slurm/shard-rerank.sh"
CHECKS=$((CHECKS + 1)); [[ -f "$CL/densevlad/rerank.shard-1-of-3.txt" ]] || fail "resubmitted shard 1"
expect_exit 0 sbatch --parsable --wait "$CL/slurm/merge-rerank.sh"
expect_exit 0 sbatch --parsable --wait --array=0-2 "$CL/slurm/shard-local-reconstruct.sh"
expect_exit 0 sbatch --parsable --wait "$CL/slurm/merge-local-reconstruct.sh"
expect_exit 0 sbatch --parsable --wait "$CL/slurm/finish.sh"
CHECKS=$((CHECKS + 1)); cmp -s "$CL/densevlad/rerank.sr.txt" "$LOCAL/densevlad/rerank.sr.txt" || fail "after resubmission, SR poses differ"
CHECKS=$((CHECKS + 1)); cmp -s "$CL/report/errors.csv" "$LOCAL/report/errors.csv" || fail "after resubmission, errors differ"

# Bad use: no sbatch on PATH is a one-line error.
expect_exit 1 env PATH=/usr/bin/nonexistent /bin/bash "$SRC/scripts/slurm/submit.sh" "${VARS[@]}"
expect_contains "$ERR" "sbatch not found" "missing Slurm named"
finish
