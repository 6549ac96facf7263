# shellcheck shell=bash
# Shared by submit.sh and merge.sbatch: how a sweep's shards and its merge job are submitted,
# so a resubmission uses exactly the options of the first submission.
#
# Settings (environment variables; submit.sh exports them, and Slurm passes the environment on to
# every job, so the merge job resubmits with the same values):
#   QMDRL_XTASK          the xtask binary (default: target/release/xtask under the repository)
#   QMDRL_SLURM_CPUS     CPUs per shard task = runs in parallel per shard (default 2)
#   QMDRL_SLURM_TIME     time limit per shard task (default 04:00:00)
#   QMDRL_SLURM_ROUNDS   how many times a sweep is submitted before the merge gives up (default 3)
# Site options (partition, account, QoS) go in Slurm's own SBATCH_PARTITION, SBATCH_ACCOUNT,
# SBATCH_QOS, which sbatch reads itself.

: "${QMDRL_SLURM_CPUS:=2}"
: "${QMDRL_SLURM_TIME:=04:00:00}"
: "${QMDRL_SLURM_ROUNDS:=3}"
export QMDRL_SLURM_CPUS QMDRL_SLURM_TIME QMDRL_SLURM_ROUNDS

# The job id printed by `sbatch --parsable` ("id" or "id;cluster").
qmdrl_job_id() {
  local line
  line=$(cat)
  echo "${line%%;*}"
}

# submit_shards ARRAY SWEEP_FILE OUT_DIR SHARDS [SWEEP ARGS...] — prints the array job id.
# ARRAY is a Slurm array spec: 1-N for a first submission, e.g. 2,5 for a resubmission.
submit_shards() {
  local array=$1 file=$2 out=$3 shards=$4
  shift 4
  sbatch --parsable --array="$array" \
    --cpus-per-task="$QMDRL_SLURM_CPUS" --time="$QMDRL_SLURM_TIME" \
    --output="$out/logs/sweep-%A_%a.out" \
    scripts/slurm/sweep.sbatch "$file" "$out" "$shards" "$@" | qmdrl_job_id
}

# submit_merge AFTER_JOB ROUND SWEEP_FILE OUT_DIR SHARDS [SWEEP ARGS...] — prints the job id.
submit_merge() {
  local after=$1 round=$2 file=$3 out=$4 shards=$5
  shift 5
  sbatch --parsable --dependency=afterany:"$after" --kill-on-invalid-dep=no \
    --cpus-per-task=1 --time=00:30:00 \
    --output="$out/logs/merge-%j.out" \
    scripts/slurm/merge.sbatch "$file" "$out" "$shards" "$round" "$@" | qmdrl_job_id
}
