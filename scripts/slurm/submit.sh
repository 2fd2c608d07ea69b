#!/usr/bin/env bash
# Runs a Makefile.eval benchmark on a Slurm cluster as job arrays (docs/CLUSTER.md):
#
#   1. prepare   one job: every artifact before the per-query stages (features, model,
#                shortlists) — `make <vars> slurm-prepare`
#   2. shards    an array job --array=0-(SHARDS-1), after prepare succeeded: task K makes the
#                shard-K outputs of every per-query stage — `make <vars> slurm-shard SHARD=K`
#   3. finish    one job, after every array task succeeded: merges the shards, evaluates and
#                writes the report — `make <vars> benchmark`
#
# Every step is the same make target a local run builds, so the results equal the local
# `make -f Makefile.eval SHARDS=N` run byte for byte. The job scripts are written to
# $RUN/slurm/ (with their logs); a failed array task is resubmitted alone with
#   sbatch --array=K --dependency=afterok:<prepare id> $RUN/slurm/shard.sh
# and the finish job is then resubmitted after it (the printed commands say how).
#
# Usage: scripts/slurm/submit.sh [--wait] [--sbatch-args "ARGS"] VAR=VALUE...
#   VAR=VALUE are Makefile.eval variables (DATASET, PIPELINES, CONFIG, OUT, SHARDS, BUILD...);
#   --wait blocks until the finish job ends and returns its exit status.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
WAIT=0
SBATCH_ARGS=""
VARS=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --wait) WAIT=1 ;;
    --sbatch-args) SBATCH_ARGS="$2"; shift ;;
    -h|--help) sed -n '2,22p' "$0"; exit 0 ;;
    *=*) VARS+=("$1") ;;
    *) echo "submit.sh: error: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
  shift
done
command -v sbatch >/dev/null || { echo "submit.sh: error: sbatch not found (is Slurm installed?)" >&2; exit 1; }

MAKE_CMD=(make --no-print-directory -C "$ROOT" -f Makefile.eval NOBUILD=1 "${VARS[@]}")
# Ask make for the run folder and the shard count, so both sides agree.
RUN="$("${MAKE_CMD[@]}" -s print-RUN)"
SHARDS="$("${MAKE_CMD[@]}" -s print-SHARDS)"
[[ "$SHARDS" =~ ^[1-9][0-9]*$ ]] || { echo "submit.sh: error: SHARDS must be a positive integer" >&2; exit 2; }
case "$RUN" in /*) ;; *) RUN="$ROOT/$RUN" ;; esac
JOBS="$RUN/slurm"
mkdir -p "$JOBS"

write_job() {  # write_job NAME MAKE-TARGET-ARGS...
  local name="$1"; shift
  {
    echo "#!/usr/bin/env bash"
    echo "#SBATCH --job-name=vloc-$name"
    echo "#SBATCH --output=$JOBS/$name-%A_%a.log"
    echo "set -euo pipefail"
    printf '%q ' "${MAKE_CMD[@]}" "$@"
    echo
  } >"$JOBS/$name.sh"
  chmod +x "$JOBS/$name.sh"
}
write_job prepare slurm-prepare
write_job shard slurm-shard 'SHARD=$SLURM_ARRAY_TASK_ID'
# The shard script must expand $SLURM_ARRAY_TASK_ID at run time: undo the quoting of it.
sed -i 's/SHARD=\\\$SLURM_ARRAY_TASK_ID/SHARD=$SLURM_ARRAY_TASK_ID/' "$JOBS/shard.sh"
write_job finish benchmark

# shellcheck disable=SC2086
prepare=$(sbatch --parsable $SBATCH_ARGS "$JOBS/prepare.sh")
# shellcheck disable=SC2086
shards=$(sbatch --parsable $SBATCH_ARGS --array=0-$((SHARDS - 1)) \
  --dependency=afterok:"$prepare" "$JOBS/shard.sh")
echo "submitted: prepare $prepare, shards $shards (array 0-$((SHARDS - 1))), logs in $JOBS"
echo "resubmit a failed shard K: sbatch --array=K --dependency=afterok:$prepare $JOBS/shard.sh"
echo "then the finish step:      sbatch --dependency=afterok:<that id> $JOBS/finish.sh"
finish_args=(--parsable --dependency=afterok:"$shards")
if [[ "$WAIT" == 1 ]]; then
  # shellcheck disable=SC2086
  status=0
  sbatch "${finish_args[@]}" --wait $SBATCH_ARGS "$JOBS/finish.sh" >"$JOBS/finish.id" || status=$?
  echo "finish job $(cat "$JOBS/finish.id") ended with status $status"
  exit "$status"
fi
# shellcheck disable=SC2086
finish=$(sbatch "${finish_args[@]}" $SBATCH_ARGS "$JOBS/finish.sh")
echo "submitted: finish $finish; results in $RUN/report when it is done"
