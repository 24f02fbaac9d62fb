#!/bin/bash
# The paper's gait study as a Slurm job array: every task works on the same output folder
# (on a shared file system) until all starts are done. Tasks may be added, cancelled or
# requeued at any time; a cancelled task's start is taken over by another task once its
# claim has stood still for STUDIES_CLAIM_TIMEOUT_S seconds (default 60).
#
#   sbatch scripts/gait_array.sbatch
#   target/release/gait --starts 50 --output /shared/gait_paper --report-only
#
# The environment can change what it runs (scripts/slurm_check.sh submits it so):
# GAIT (the binary), OUTPUT (the folder), STARTS, GAIT_ARGS (more options, e.g. --config).
#SBATCH --job-name=gait
#SBATCH --array=1-10
#SBATCH --cpus-per-task=2
#SBATCH --time=12:00:00
set -euo pipefail
GAIT=${GAIT:-target/release/gait}
OUTPUT=${OUTPUT:-/shared/gait_paper}
# shellcheck disable=SC2086 # GAIT_ARGS is a list of options
srun "$GAIT" --starts "${STARTS:-50}" --threads "${SLURM_CPUS_PER_TASK:-1}" --output "$OUTPUT" ${GAIT_ARGS:-}
