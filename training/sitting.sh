# Sourced by resume.sh and cooldown.sh (after they set `here` and USAGE): checks the arguments
# (VARIANT AMOUNT [THREADS]), sets variant, threads, VENV, WORK, NICE and py, makes what training
# needs (data.sh), reads TRAIN_FOLDERS (folders.sh) and changes to the training folder.
[ $# -ge 2 ] || { echo "usage: $0 $USAGE" >&2; exit 2; }
variant="$1"
threads="${3:-2}"
case "$variant" in rgb|rgbd) ;; *) echo "variant must be rgb or rgbd, not $variant" >&2; exit 2 ;; esac
VENV="${VENV:-$here/../target/venv-train}"
WORK="${WORK:-$here/../target/training-work}"
NICE="${NICE:-19}"
"$here/data.sh"
. "$here/folders.sh"
py="$VENV/bin/python"
cd "$here"
