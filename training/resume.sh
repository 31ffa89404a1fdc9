#!/usr/bin/env bash
# Continues the committed training of one detector variant from training/state/VARIANT for MINUTES
# minutes (a fresh start if that folder has no last.pt): builds sharpy, makes the venv, renders the
# training and held-out data from their seeds if missing, trains, and leaves last.pt and the
# appended log.jsonl in the state folder (commit them to hand the run on).
# Usage: training/resume.sh rgb|rgbd MINUTES [THREADS]
#   env: VENV=/tmp/venv-train WORK=/tmp TARGET=target (the repository's) NICE=19
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
[ $# -ge 2 ] || { echo "usage: $0 rgb|rgbd MINUTES [THREADS]" >&2; exit 2; }
variant="$1"
minutes="$2"
threads="${3:-2}"
case "$variant" in rgb|rgbd) ;; *) echo "variant must be rgb or rgbd, not $variant" >&2; exit 2 ;; esac
VENV="${VENV:-/tmp/venv-train}"
WORK="${WORK:-/tmp}"
NICE="${NICE:-19}"

"$here/data.sh"
. "$here/folders.sh"
py="$VENV/bin/python"
cd "$here"
exec nice -n "$NICE" "$py" train.py --input "$variant" --state "state/$variant" \
  --data "${TRAIN_FOLDERS[@]}" \
  --eval-data "$WORK/sharpy-eval" --minutes "$minutes" --threads "$threads"
