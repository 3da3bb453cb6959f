#!/bin/bash
# ipva sweep "{{name}}"{{stage_words}}: a SLURM array job ({{shards}} shards, {{points}} points, {{per_task}} shard(s) per task).
# Written by `ipva slurm submit` from slurm/array.sbatch (the repository's template), the spec's
# [slurm] section and the command line. Task T runs shards T*{{per_task}} .. T*{{per_task}}+{{per_task}}-1,
# where T is $SLURM_ARRAY_TASK_ID plus this script's first argument (the offset of an array
# beyond the cluster's MaxArraySize; 0 if none). A task stopped by SIGTERM (time limit,
# preemption, scancel) keeps every finished point, and a rerun computes only the rest:
#   {{resume}}
{{sbatch}}

set -euo pipefail
{{setup}}
TASK=$(( ${1:-0} + SLURM_ARRAY_TASK_ID ))
FIRST=$(( TASK * {{per_task}} ))
LAST=$(( FIRST + {{per_task}} - 1 ))
if (( LAST > {{last}} )); then LAST={{last}}; fi
echo "[ipva] task ${SLURM_ARRAY_JOB_ID:-?}_${SLURM_ARRAY_TASK_ID:-?} of {{name}} (shards $FIRST-$LAST of {{shards}}) on $(hostname) at $(date -u +%Y-%m-%dT%H:%M:%SZ)"
exec {{ipva}} run {{spec}} --out {{out}}{{stage_arg}} --shard "$FIRST-$LAST/{{shards}}" --threads "${SLURM_CPUS_PER_TASK:-{{cpus}}}"
