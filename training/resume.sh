#!/usr/bin/env bash
# Continues the committed training of one detector variant from training/state/VARIANT for MINUTES
# minutes (a fresh start if that folder has no last.pt): builds sharpy, makes the venv, renders the
# training and held-out data from their seeds if missing, trains, and leaves last.pt and the
# appended log.jsonl in the state folder (commit them to hand the run on).
# Usage: training/resume.sh rgb|rgbd MINUTES [THREADS]
#   env: VENV=target/venv-train WORK=target/training-work TARGET=target (the repository's) NICE=19
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
USAGE="rgb|rgbd MINUTES [THREADS]"
. "$here/sitting.sh"
minutes="$2"
exec nice -n "$NICE" "$py" train.py --input "$variant" --state "state/$variant" \
  --data "${TRAIN_FOLDERS[@]}" \
  --eval-data "$WORK/sharpy-eval" --minutes "$minutes" --threads "$threads"
