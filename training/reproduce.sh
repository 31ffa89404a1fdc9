#!/usr/bin/env bash
# Trains a detector variant from scratch (not from the committed state) and assesses it: data, a
# fresh run of MINUTES minutes into $WORK/sharpy-repro/VARIANT, export, contract and tract checks,
# held-out figures and the tracking gates (assess.sh).
# Usage: training/reproduce.sh rgb|rgbd [MINUTES] [THREADS]   (env: VENV WORK TARGET, see data.sh)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
variant="${1:?usage: $0 rgb|rgbd [MINUTES] [THREADS]}"
minutes="${2:-120}"
threads="${3:-2}"
VENV="${VENV:-$here/../target/venv-train}"
WORK="${WORK:-$here/../target/training-work}"
state="$WORK/sharpy-repro/$variant"

"$here/data.sh"
. "$here/folders.sh"
cd "$here"
nice -n 19 "$VENV/bin/python" train.py --fresh --input "$variant" --state "$state" \
  --data "$WORK/sharpy-train" "${TRAIN_FOLDERS[@]}" \
  --eval-data "$WORK/sharpy-eval" --minutes "$minutes" --threads "$threads"
"$here/assess.sh" "$state" "$WORK/sharpy-repro/$variant-assess"
