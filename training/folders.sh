# Sourced by resume.sh and reproduce.sh: the training data folders under $WORK that a sitting of
# the committed state reads (data.sh renders them; seed 1 is left out to keep the page cache
# within the machine's memory, training/README.md).
TRAIN_FOLDERS=("$WORK/sharpy-train2" "$WORK/sharpy-train3" "$WORK/sharpy-train4" "$WORK/sharpy-train5"
               "$WORK/sharpy-train6")
