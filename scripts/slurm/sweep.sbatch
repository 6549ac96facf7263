#!/usr/bin/env bash
# One shard of a sweep per array task. Submitted by scripts/slurm/submit.sh (and resubmitted by
# merge.sbatch), which pass the options; by hand:
#   sbatch --array=1-N scripts/slurm/sweep.sbatch SWEEP_FILE OUT_DIR N [--set KEY=VALUE ...]
# The shard count N is an argument, not $SLURM_ARRAY_TASK_COUNT: a task resubmitted alone
# (--array=K) has a task count of 1.
#SBATCH --job-name=qmdrl-sweep
#SBATCH --cpus-per-task=2
#SBATCH --time=04:00:00
set -euo pipefail
if [ $# -lt 3 ]; then
  echo "usage: sbatch --array=1-N $0 SWEEP_FILE OUT_DIR N [--set KEY=VALUE ...]" >&2
  exit 2
fi
file=$1 out=$2 shards=$3
shift 3
k=${SLURM_ARRAY_TASK_ID:?submit this script as an array job (sbatch --array=1-N)}
cd "${SLURM_SUBMIT_DIR:-.}"
xtask=${QMDRL_XTASK:-target/release/xtask}
dir="$out/shard-$k"
mkdir -p "$dir"
# The merge job counts a shard as complete when its folder has summary.csv, which the sweep writes
# only after every run of the shard has finished. Remove an old one so it never counts for this
# attempt.
rm -f "$dir/summary.csv"
echo "shard $k/$shards of $file into $dir: job ${SLURM_JOB_ID:-?} on $(hostname) at $(date -u +%FT%TZ)"
# exec: the sweep becomes the batch step's only process, so the signals Slurm sends land on it:
# scancel, pre-emption and time limits send SIGTERM to every process of the job, then SIGKILL
# after KillWait; `scancel --batch --signal=TERM` signals the batch shell alone, which is now the
# sweep, and `--full` every process of the batch step. (`scancel --signal=TERM` without --full or
# --batch signals job steps started with srun only, so it does not reach this job.)
# On SIGTERM the sweep checkpoints and exits with status 75 (interrupted, resumable); killed
# outright, it leaves nothing that blocks a rerun. Either way the shard has no summary.csv and the
# merge job resubmits it; finished runs are skipped and interrupted ones resume.
exec "$xtask" sweep "$file" --jobs "${SLURM_CPUS_PER_TASK:-1}" --shard "$k/$shards" --out "$dir" "$@"
