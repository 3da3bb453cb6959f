#!/bin/bash
# ipva sweep "{{name}}": a SLURM array job, one task per shard ({{shards}} shards, {{points}} points).
# Written by `ipva slurm submit` from slurm/array.sbatch (the repository's template), the spec's
# [slurm] section and the command line. Each task runs one shard; a task stopped by SIGTERM (time
# limit, preemption, scancel) keeps every finished point, and a rerun computes only the rest:
#   {{resume}}
{{sbatch}}

set -euo pipefail
{{setup}}
echo "[ipva] task ${SLURM_ARRAY_JOB_ID:-?}_${SLURM_ARRAY_TASK_ID:-?} of {{name}} on $(hostname) at $(date -u +%Y-%m-%dT%H:%M:%SZ)"
exec {{ipva}} run {{spec}} --out {{out}} --shard "${SLURM_ARRAY_TASK_ID}/{{shards}}" --threads "${SLURM_CPUS_PER_TASK:-{{cpus}}}"
