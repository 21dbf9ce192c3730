#!/usr/bin/env bash
# Submit a dpmc campaign to Slurm as N shards and a merge job that waits for all of them:
#   deploy/slurm/submit.sh CAMPAIGN OUT N [extra sbatch options...]
# Prints the array job id and the merge job id. OUT must be on storage every node sees.
# DPMC_COMMAND=capability submits a capability study instead of a run.
set -euo pipefail
if [ $# -lt 3 ]; then
  echo "usage: $0 CAMPAIGN OUT N [sbatch options...]" >&2
  exit 2
fi
here=$(cd "$(dirname "$0")" && pwd)
campaign=$(realpath "$1"); out=$(realpath -m "$2"); n=$3; shift 3
case $n in ''|*[!0-9]*|0) echo "$0: N must be a whole number of at least 1, not '$n'" >&2; exit 2;; esac
mkdir -p "$out"
# Check the campaign before queueing anything: bad input fails here, not in N jobs.
"${DPMC:-dpmc}" check "$campaign" >/dev/null
export DPMC_CAMPAIGN=$campaign DPMC_OUT=$out
array=$(sbatch --parsable --export=ALL --array=1-"$n" --chdir="$out" "$@" "$here/shards.sbatch")
array=${array%%;*}
merge=$(sbatch --parsable --export=ALL --dependency=afterok:"$array" --kill-on-invalid-dep=yes \
  --chdir="$out" "$@" "$here/merge.sbatch")
echo "shards: job $array (array 1-$n); merge: job ${merge%%;*} -> $out/merged"
