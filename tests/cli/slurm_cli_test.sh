#!/usr/bin/env bash
# The benchmark on a real one-node Slurm (scripts/slurm/local-cluster.sh starts munged,
# slurmctld and slurmd from Debian's packages; stopped by PID at the end): job arrays over
# SHARDS=3 chained with --dependency=afterok, from generating the dataset to the report, give
# the local make run's results byte for byte; a failed task is picked up by a second submit.sh,
# and a shard removed afterwards is resubmitted alone by hand.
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

# The same benchmark as Slurm steps over SHARDS=3, from nothing: the dataset generated as an
# array of 3 vloc-synth shards, then train, extract (array), merge, retrieve, rerank and
# local-reconstruct (arrays) and finish. One local-reconstruct task fails (its output path is
# taken by a directory, as a broken node would leave it): the run stops there and the jobs after
# it are cancelled (kill_invalid_depend), not left pending.
CVARS=(NOBUILD=1 BUILD="$BUILD_DIR" CONFIG=tiny DATA="$WORK/cdata" DATASET="$WORK/cdata/city-tiny"
       PIPELINES="outdoor outdoor-sfm-init" OUT="$WORK/cluster" SHARDS=3)
CL="$WORK/cluster/city-tiny-tiny"
expect_exit 0 "$SRC/scripts/slurm/submit.sh" --dry-run "${CVARS[@]}"
expect_contains "$OUT" "would submit: generate (array 0-2)" "a missing synthetic dataset is generated"
mkdir -p "$CL/densevlad/lr-sfm-init.shard-2-of-3.jsonl"
expect_exit 1 "$SRC/scripts/slurm/submit.sh" --wait "${CVARS[@]}"
expect_contains "$OUT" "extract (array 0-2)" "an array job over the extraction shards"
expect_contains "$OUT" "shard-rerank (array 0-2)" "an array job over the rerank shards"
expect_contains "$OUT" "shard-local-reconstruct (array 0-2)" "an array over the local-reconstruct shards"
for k in 0 1 2; do
  CHECKS=$((CHECKS + 1)); [[ -f "$CL/densevlad/rerank.shard-$k-of-3.txt" ]] || fail "shard $k output"
  CHECKS=$((CHECKS + 1)); [[ -f "$CL/sift-mapping.shard-$k-of-3.h5" ]] || fail "extraction shard $k"
  CHECKS=$((CHECKS + 1)); ls "$CL"/slurm/shard-rerank-*_"$k".log >/dev/null 2>&1 || fail "array task $k log"
done
CHECKS=$((CHECKS + 1)); [[ -f "$WORK/cdata/city-tiny/mapping/sensors/records_camera.txt" ]] || fail "generated dataset"
CHECKS=$((CHECKS + 1)); [[ ! -f "$CL/report/evaluation.json" ]] || fail "a report after a failed task"
expect_exit 0 /usr/bin/python3 "$SRC/scripts/slurm/steps.py" "$CL"
expect_contains "$OUT" "generate" "steps.py lists the generation"
CHECKS=$((CHECKS + 1))
echo "$OUT" | awk '$1 == "shard-local-reconstruct" && $3 == 1 {found = 1} END {exit !found}' \
  || fail "steps.py counts the failed task: $OUT"
expect_exit 1 "$SRC/scripts/slurm/submit.sh" "${CVARS[@]}" DATA=/nonexistent DATASET=/nonexistent/mine
expect_contains "$ERR" "not found" "a missing dataset that cannot be generated"

# Repaired, submit.sh again: the finished steps are skipped, only the failed task and the
# steps after it run, and the results equal the local run's byte for byte.
rmdir "$CL/densevlad/lr-sfm-init.shard-2-of-3.jsonl"
expect_exit 0 "$SRC/scripts/slurm/submit.sh" --wait "${CVARS[@]}"
for step in train extract merge-extract retrieve shard-rerank merge-rerank; do
  expect_contains "$OUT" "done:      $step" "the finished step $step is not resubmitted"
done
expect_contains "$OUT" "shard-local-reconstruct (array 2)" "only the failed task is resubmitted"
for f in densevlad/rerank.txt densevlad/rerank.nn.txt densevlad/rerank.sr.txt report/errors.csv \
         report/table.md densevlad/lr-sfm-init.5dof.txt; do
  CHECKS=$((CHECKS + 1)); cmp -s "$CL/$f" "$LOCAL/$f" || fail "Slurm $f differs from the local run"
done

# Resubmit one array task alone by hand (docs/CLUSTER.md), then the later steps.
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
