#!/usr/bin/env bash
# Runs after every task of a sweep array has ended, however it ended (--dependency=afterany):
# `afterok` would never fire once a task was pre-empted, cancelled or timed out. Submitted by
# scripts/slurm/submit.sh:
#   sbatch --dependency=afterany:ARRAY_JOB scripts/slurm/merge.sbatch SWEEP_FILE OUT_DIR N ROUND [--set ...]
# - every shard complete (OUT_DIR/shard-K/summary.csv for K = 1..N): merge them into OUT_DIR/merged;
# - otherwise, in round < QMDRL_SLURM_ROUNDS: resubmit the incomplete shards (they resume) and
#   another merge job after them, round + 1;
# - otherwise fail, naming the incomplete shards and their logs.
#SBATCH --job-name=qmdrl-merge
#SBATCH --cpus-per-task=1
#SBATCH --time=00:30:00
set -euo pipefail
if [ $# -lt 4 ]; then
  echo "usage: sbatch --dependency=afterany:JOB $0 SWEEP_FILE OUT_DIR N ROUND [--set ...]" >&2
  exit 2
fi
file=$1 out=$2 shards=$3 round=$4
shift 4
cd "${SLURM_SUBMIT_DIR:-.}"
# shellcheck source=scripts/slurm/lib.sh
source scripts/slurm/lib.sh
xtask=${QMDRL_XTASK:-target/release/xtask}

dirs=()
missing=()
for k in $(seq 1 "$shards"); do
  dirs+=("$out/shard-$k")
  [ -f "$out/shard-$k/summary.csv" ] || missing+=("$k")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "round $round: all $shards shards complete; merging into $out/merged"
  exec "$xtask" merge "${dirs[@]}" --out "$out/merged"
fi
list=$(IFS=,; echo "${missing[*]}")
if [ "$round" -ge "$QMDRL_SLURM_ROUNDS" ]; then
  echo "ERROR: round $round of $QMDRL_SLURM_ROUNDS: shard(s) $list of $file are still incomplete;" \
       "no merge. See the shard logs in $out/logs (sweep-*_K.out), fix the cause and submit again:" \
       "finished runs are kept." >&2
  exit 1
fi
next=$((round + 1))
array=$(submit_shards "$list" "$file" "$out" "$shards" "$@")
merge=$(submit_merge "$array" "$next" "$file" "$out" "$shards" "$@")
echo "round $round: shard(s) $list incomplete (pre-empted, cancelled, timed out or failed);" \
     "resubmitted as array job $array, round $next of $QMDRL_SLURM_ROUNDS; merge job $merge follows"
