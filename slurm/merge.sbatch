#!/bin/bash
# ipva sweep "{{name}}"{{stage_words}}: {{then_words}}. `ipva slurm submit` submits it with
# --dependency=afterok:<array job> --kill-on-invalid-dep=yes, so it starts once every shard
# task succeeded, and is cancelled (not left pending) when one fails. Resubmit with:
#   {{resume}}
{{sbatch}}

set -euo pipefail
{{setup}}
echo "[ipva] {{job_words}} ${SLURM_JOB_ID:-?} of {{name}} on $(hostname) at $(date -u +%Y-%m-%dT%H:%M:%SZ)"
exec {{ipva}} {{then}} {{out}}
