#!/usr/bin/env bash
# Submit a sweep to Slurm: an array of SHARDS tasks (one `cargo xtask sweep --shard K/SHARDS`
# each) and a merge job that runs after all of them, however they ended. The merge job checks
# that every shard is complete; if one was pre-empted, cancelled or timed out it resubmits the
# incomplete shards (they resume from their checkpoints) and another merge job after them.
#
#   scripts/slurm/submit.sh SWEEP_FILE OUT_DIR SHARDS [--set KEY=VALUE ...]
#
# Build first, once, on the login node: cargo build --release -p xtask
# Settings: see scripts/slurm/lib.sh (QMDRL_SLURM_CPUS, QMDRL_SLURM_TIME, QMDRL_SLURM_ROUNDS).
set -euo pipefail
if [ $# -lt 3 ]; then
  echo "usage: $0 SWEEP_FILE OUT_DIR SHARDS [--set KEY=VALUE ...]" >&2
  exit 2
fi
file=$(realpath "$1")
out=$(realpath -m "$2")
shards=$3
shift 3
case "$shards" in
  '' | *[!0-9]* | 0) echo "SHARDS must be a positive number, got '$shards'" >&2; exit 2 ;;
esac
cd "$(dirname "$0")/../.."   # the repository: jobs start here ($SLURM_SUBMIT_DIR)
QMDRL_XTASK=$(realpath -m "${QMDRL_XTASK:-target/release/xtask}")
export QMDRL_XTASK
if [ ! -x "$QMDRL_XTASK" ]; then
  echo "no xtask binary at $QMDRL_XTASK: build it first (cargo build --release -p xtask)" >&2
  exit 1
fi
# shellcheck source=scripts/slurm/lib.sh
source scripts/slurm/lib.sh
mkdir -p "$out/logs"
array=$(submit_shards "1-$shards" "$file" "$out" "$shards" "$@")
merge=$(submit_merge "$array" 1 "$file" "$out" "$shards" "$@")
echo "submitted sweep $file as array job $array ($shards shards) and merge job $merge"
echo "logs in $out/logs, merged summary in $out/merged"
