#!/usr/bin/env bash
# One shard of a dpmc campaign per array task. Submitted by submit.sh as
#   sbatch --array=1-N shards.sbatch
# with DPMC_CAMPAIGN and DPMC_OUT exported (DPMC_OUT on storage every node sees), and
# DPMC_COMMAND=run (default) or capability (a capability study sharded by configuration x heading).
#SBATCH --job-name=dpmc-shard
#SBATCH --cpus-per-task=4
#SBATCH --time=04:00:00
#SBATCH --output=%x-%A_%a.log
# A preempted or cancelled task is requeued and resumes from its partial file.
#SBATCH --requeue
set -euo pipefail
: "${DPMC_CAMPAIGN:?export DPMC_CAMPAIGN (the campaign file)}"
: "${DPMC_OUT:?export DPMC_OUT (the shared output folder)}"
DPMC=${DPMC:-dpmc}
# --shard auto reads SLURM_ARRAY_TASK_ID / _MIN / _COUNT; the shard writes DPMC_OUT/shard-I-of-N.
# SIGTERM (scancel, preemption, time limit) makes dpmc stop after flushing its finished work.
exec "$DPMC" "${DPMC_COMMAND:-run}" "$DPMC_CAMPAIGN" --shard auto --out "$DPMC_OUT" \
  --backend "${DPMC_BACKEND:-auto}" --threads "${SLURM_CPUS_PER_TASK:-0}" ${DPMC_RUN_ARGS:-}
