#!/usr/bin/env bash
# Merge the shards of a dpmc campaign once every array task has succeeded. Submitted by
# submit.sh with --dependency=afterok:<array job id>.
#SBATCH --job-name=dpmc-merge
#SBATCH --cpus-per-task=1
#SBATCH --time=00:30:00
#SBATCH --output=%x-%j.log
set -euo pipefail
: "${DPMC_CAMPAIGN:?export DPMC_CAMPAIGN (the campaign file)}"
: "${DPMC_OUT:?export DPMC_OUT (the shared output folder)}"
DPMC=${DPMC:-dpmc}
# merge refuses shards of another campaign, version, seed count or data, and names missing ones.
exec "$DPMC" merge "$DPMC_OUT" --campaign "$DPMC_CAMPAIGN" --out "$DPMC_OUT/merged" ${DPMC_MERGE_ARGS:-}
