#!/usr/bin/env bash
# Branches a cooldown off the committed stable training of one variant: starts from
# training/state/VARIANT/last.pt (left untouched), decays the learning rate linearly to zero over
# STEPS steps and writes training/state/VARIANT-cooldown/ (last.pt, log.jsonl), the state a model
# to ship is exported from (assess.sh training/state/VARIANT-cooldown OUT). A later stable sitting
# (resume.sh) continues the stable run, and a new cooldown branches again and replaces this one.
# Usage: training/cooldown.sh rgb|rgbd STEPS [THREADS]
#   env: VENV=target/venv-train WORK=target/training-work TARGET=target (the repository's) NICE=19
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
USAGE="rgb|rgbd STEPS [THREADS]"
. "$here/sitting.sh"
steps="$2"
rm -rf "state/$variant-cooldown"  # a new branch replaces the old one (the stable log keeps the history)
exec nice -n "$NICE" "$py" train.py --input "$variant" --cooldown-from "state/$variant" \
  --state "state/$variant-cooldown" --cooldown-steps "$steps" --data "${TRAIN_FOLDERS[@]}" \
  --eval-data "$WORK/sharpy-eval" --minutes 100000 --threads "$threads"
