#!/usr/bin/env bash
# Runs a Makefile.eval benchmark on a Slurm cluster as job arrays (docs/CLUSTER.md). Steps, each
# after the previous one succeeded (--dependency=afterok):
#
#   generate       array: a synthetic dataset (data/<scene>-<size>) not made yet, its views in
#                  SHARDS parts (`make slurm-shard-generate SHARD=K`)
#   train          one job: the run's dataset record and the retrieval models
#   extract        array: shard K of every feature file (`make slurm-shard-extract SHARD=K`)
#   merge-extract  one job: the merged feature files
#   retrieve       one job: the shortlists
#   shard-S, merge-S  for each per-query stage S (rerank, then local-reconstruct when the
#                  pipelines use it): an array over the query shards, then one merge job
#   finish         one job: evaluates and writes the report (`make benchmark`)
#
# Resumable: the run folder is the state. A step whose make target is already up to date is
# not submitted, and an array only gets the tasks that are not done, so running submit.sh again
# after an interruption (a killed job, a time limit, a machine that went away) picks up where
# the first run stopped. Every step is the same make target a local run builds, so the results
# equal the local `make -f Makefile.eval SHARDS=N` run byte for byte. The job scripts are in
# $RUN/slurm/ with their logs; each task's wall time, CPU time and peak memory is recorded in
# $RUN/slurm/steps/ (summary: scripts/slurm/steps.py $RUN). A failed array task K can also be
# resubmitted alone: sbatch --array=K $RUN/slurm/shard-<stage>.sh, then the later steps.
#
# Usage: scripts/slurm/submit.sh [--wait] [--dry-run] [--sbatch-args "ARGS"]
#                                [--array-args "ARGS"] VAR=VALUE...
#   VAR=VALUE are Makefile.eval variables (DATASET, PIPELINES, CONFIG, OUT, SHARDS, BUILD...);
#   --sbatch-args go to every sbatch, --array-args to the array jobs only (e.g.
#   "--cpus-per-task=1": the stages then use one thread per task, SLURM_CPUS_PER_TASK);
#   --dry-run prints what would be submitted; --wait blocks until the finish job ends and
#   returns its exit status.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
WAIT=0
DRY=0
SBATCH_ARGS=""
ARRAY_ARGS=""
VARS=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --wait) WAIT=1 ;;
    --dry-run) DRY=1 ;;
    --sbatch-args) SBATCH_ARGS="${2:-}"; shift ;;
    --array-args) ARRAY_ARGS="${2:-}"; shift ;;
    -h|--help) sed -n '2,30p' "$0"; exit 0 ;;
    *=*) VARS+=("$1") ;;
    *) echo "submit.sh: error: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
  shift
done
command -v sbatch >/dev/null || { echo "submit.sh: error: sbatch not found (is Slurm installed?)" >&2; exit 1; }

MAKE_CMD=(make --no-print-directory -C "$ROOT" -f Makefile.eval NOBUILD=1 "${VARS[@]}")
# Ask make for the run folder, the shard count and the dataset, so both sides agree.
print_var() { "${MAKE_CMD[@]}" -s "print-$1"; }
RUN="$(print_var RUN)"
SHARDS="$(print_var SHARDS)"
[[ "$SHARDS" =~ ^[1-9][0-9]*$ ]] || { echo "submit.sh: error: SHARDS must be a positive integer" >&2; exit 2; }
case "$RUN" in /*) ;; *) RUN="$ROOT/$RUN" ;; esac
JOBS="$RUN/slurm"
GENERATE=0
RECORDS="$(print_var DATASET_RECORDS)"
case "$RECORDS" in /*) ;; *) RECORDS="$ROOT/$RECORDS" ;; esac
DATASET="$(print_var DATASET)"
if [[ ! -f "$RECORDS" ]]; then
  name="$(basename "$DATASET")"
  [[ "$name" =~ ^(city|street|building)-(tiny|small|large)$ ]] || {
    echo "submit.sh: error: dataset $DATASET not found (only data/<city|street|building>-<size> is generated)" >&2
    exit 1; }
  GENERATE=1
fi
mkdir -p "$JOBS/steps"

# An earlier submission still in the queue would run the same tasks twice.
if [[ -s "$JOBS/submitted.txt" ]] && command -v squeue >/dev/null; then
  ids="$(paste -sd, "$JOBS/submitted.txt")"
  live="$(squeue -h -j "$ids" -o '%i %j %T' 2>/dev/null || true)"
  if [[ -n "$live" ]]; then
    echo "submit.sh: error: jobs of an earlier submission of $RUN are still queued or running" \
      "($(echo "$live" | awk '{print $1}' | paste -sd' ')); wait for them or scancel them" >&2
    exit 1
  fi
fi

# is_done TARGET [SHARD=K]: is the make target up to date (`make -q` exits 0)?
is_done() { "${MAKE_CMD[@]}" -q "$@" >/dev/null 2>&1; }

write_job() {  # write_job NAME LOG-SUFFIX MAKE-TARGET-ARGS...
  local name="$1" log="$2"; shift 2
  {
    echo "#!/usr/bin/env bash"
    echo "#SBATCH --job-name=vloc-$name"
    echo "#SBATCH --output=$JOBS/$name-$log.log"
    echo "set -uo pipefail"
    echo "# Each task records its wall, CPU and peak memory in $JOBS/steps/ (scripts/slurm/steps.py)."
    echo "rec=\"$JOBS/steps/$name.\${SLURM_JOB_ID:-0}.\${SLURM_ARRAY_TASK_ID:-x}\""
    echo "# A task given --cpus-per-task keeps its OpenMP/BLAS threads (FAISS) to it as well."
    echo "[[ -n \"\${SLURM_CPUS_PER_TASK:-}\" ]] && export OMP_NUM_THREADS=\"\$SLURM_CPUS_PER_TASK\" OPENBLAS_NUM_THREADS=\"\$SLURM_CPUS_PER_TASK\""
    echo "start=\$(date +%s.%N)"
    echo "TIME=(); [[ -x /usr/bin/time ]] && TIME=(/usr/bin/time -o \"\$rec.time\" -f 'wall=%e user=%U sys=%S max_rss_kb=%M')"
    printf '"${TIME[@]}" '
    printf '%q ' "${MAKE_CMD[@]}" "$@"
    echo
    echo "rc=\$?"
    echo "echo \"step=$name task=\${SLURM_ARRAY_TASK_ID:-x} job=\${SLURM_JOB_ID:-0} start=\$start end=\$(date +%s.%N) rc=\$rc \$(tail -n 1 \"\$rec.time\" 2>/dev/null)\" >\"\$rec.txt\""
    echo "rm -f \"\$rec.time\""
    echo "exit \$rc"
  } >"$JOBS/$name.sh"
  chmod +x "$JOBS/$name.sh"
}

STAGES="$(print_var SLURM_STAGES)"
STEPS=()            # name, kind (array | one), make target
add_step() { STEPS+=("$1|$2|$3"); }
[[ "$GENERATE" == 1 ]] && add_step generate array slurm-shard-generate
add_step train one slurm-train
add_step extract array slurm-shard-extract
add_step merge-extract one slurm-merge-extract
add_step retrieve one slurm-retrieve
for stage in $STAGES; do
  add_step "shard-$stage" array "slurm-shard-$stage"
  add_step "merge-$stage" one "slurm-merge-$stage"
done
add_step finish one benchmark

last=""
[[ "$DRY" == 1 ]] || : >"$JOBS/submitted.txt"
for step in "${STEPS[@]}"; do
  IFS='|' read -r name kind target <<<"$step"
  if [[ "$kind" == array ]]; then
    write_job "$name" %A_%a "$target" 'SHARD=$SLURM_ARRAY_TASK_ID'
    # The shard script must expand $SLURM_ARRAY_TASK_ID at run time: undo the quoting of it.
    sed -i 's/SHARD=\\\$SLURM_ARRAY_TASK_ID/SHARD=$SLURM_ARRAY_TASK_ID/' "$JOBS/$name.sh"
  else
    write_job "$name" %j "$target"
  fi
  # What is left of this step (nothing before it was submitted: make can tell).
  todo=""
  if [[ -z "$last" ]]; then
    if [[ "$kind" == array && "$target" != slurm-shard-generate ]]; then
      for ((k = 0; k < SHARDS; k++)); do is_done "$target" SHARD=$k || todo+="${todo:+,}$k"; done
    elif [[ "$kind" == array ]]; then
      todo="0-$((SHARDS - 1))"
    elif [[ "$name" == finish ]] || ! is_done "$target"; then
      todo=all
    fi
    if [[ -z "$todo" ]]; then echo "done:      $name"; continue; fi
  else
    [[ "$kind" == array ]] && todo="0-$((SHARDS - 1))" || todo=all
  fi
  args=(--parsable)
  [[ -n "$last" ]] && args+=(--dependency=afterok:"$last")
  [[ "$kind" == array ]] && args+=(--array="$todo")
  # shellcheck disable=SC2206
  extra=($SBATCH_ARGS)
  # shellcheck disable=SC2206
  [[ "$kind" == array ]] && extra+=($ARRAY_ARGS)
  desc="$name"; [[ "$kind" == array ]] && desc="$name (array $todo)"
  if [[ "$DRY" == 1 ]]; then
    echo "would submit: $desc${last:+ after the step before}"
    last="dry"
    continue
  fi
  if [[ "$name" == finish && "$WAIT" == 1 ]]; then
    status=0
    sbatch "${args[@]}" --wait "${extra[@]}" "$JOBS/finish.sh" >"$JOBS/finish.id" || status=$?
    cat "$JOBS/finish.id" >>"$JOBS/submitted.txt"
    # A job cancelled before it ran (a failed dependency) can leave sbatch --wait at 0: the
    # finish task's own record says whether it ran and succeeded.
    if [[ "$status" == 0 ]] && ! grep -qs ' rc=0 ' "$JOBS/steps/finish.$(cat "$JOBS/finish.id").x.txt"; then
      status=cancelled
    fi
    if [[ "$status" != 0 ]]; then
      echo "finish job $(cat "$JOBS/finish.id") did not succeed (sbatch status $status): a step" \
        "failed or was cancelled; see scripts/slurm/steps.py $RUN and the logs in $JOBS," \
        "then run submit.sh again to resume"
      exit 1
    fi
    echo "finish job $(cat "$JOBS/finish.id") ended with status 0"
    exit 0
  fi
  id="$(sbatch "${args[@]}" "${extra[@]}" "$JOBS/$name.sh")"
  echo "$id" >>"$JOBS/submitted.txt"
  echo "submitted: $desc job $id${last:+ after $last}"
  [[ "$kind" == array ]] && echo "  resubmit a failed task K: sbatch --array=K $JOBS/$name.sh, then the later steps"
  last="$id"
done
[[ "$DRY" == 1 ]] && exit 0
echo "logs in $JOBS; results in $RUN/report when the finish job is done (progress: squeue," \
  "scripts/slurm/steps.py $RUN)"
