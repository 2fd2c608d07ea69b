#!/usr/bin/env bash
# Runs a Makefile.eval benchmark on a Slurm cluster as job arrays (docs/CLUSTER.md):
#
#   1. prepare   one job: every artifact before the per-query stages (features, model,
#                shortlists) — `make <vars> slurm-prepare`
#   2. per stage for each per-query stage S (rerank, then local-reconstruct when the
#                pipelines use it): an array job --array=0-(SHARDS-1) whose task K makes
#                shard K (`make <vars> slurm-shard-S SHARD=K`), then one merge job
#                (`make <vars> slurm-merge-S`), each after the previous step succeeded
#   3. finish    one job: evaluates and writes the report — `make <vars> benchmark`
#
# Every step is the same make target a local run builds, so the results equal the local
# `make -f Makefile.eval SHARDS=N` run byte for byte. The job scripts are written to
# $RUN/slurm/ (with their logs); a failed array task is resubmitted alone with
#   sbatch --array=K $RUN/slurm/shard-<stage>.sh
# followed by the later steps' scripts (merge-<stage>.sh, ..., finish.sh) with
# --dependency=afterok on it.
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
STAGES="$("${MAKE_CMD[@]}" -s print-SLURM_STAGES)"
write_job prepare slurm-prepare
for stage in $STAGES; do
  write_job "shard-$stage" "slurm-shard-$stage" 'SHARD=$SLURM_ARRAY_TASK_ID'
  # The shard script must expand $SLURM_ARRAY_TASK_ID at run time: undo the quoting of it.
  sed -i 's/SHARD=\\\$SLURM_ARRAY_TASK_ID/SHARD=$SLURM_ARRAY_TASK_ID/' "$JOBS/shard-$stage.sh"
  write_job "merge-$stage" "slurm-merge-$stage"
done
write_job finish benchmark

# shellcheck disable=SC2086
last=$(sbatch --parsable $SBATCH_ARGS "$JOBS/prepare.sh")
echo "submitted: prepare $last; logs in $JOBS"
for stage in $STAGES; do
  # shellcheck disable=SC2086
  array=$(sbatch --parsable $SBATCH_ARGS --array=0-$((SHARDS - 1)) \
    --dependency=afterok:"$last" "$JOBS/shard-$stage.sh")
  # shellcheck disable=SC2086
  merged=$(sbatch --parsable $SBATCH_ARGS --dependency=afterok:"$array" "$JOBS/merge-$stage.sh")
  echo "submitted: $stage shards $array (array 0-$((SHARDS - 1))) after $last, merge $merged"
  echo "  resubmit a failed shard K: sbatch --array=K $JOBS/shard-$stage.sh, then the later steps"
  last=$merged
done
finish_args=(--parsable --dependency=afterok:"$last")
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
