# Sourced by resume.sh and reproduce.sh: the training data folders under $WORK that a sitting of
# the committed state reads (data.sh renders them; seeds 1, 2 and 3 are left out to keep the page
# cache within the machine's memory, training/README.md). A folder named twice is drawn from twice
# as often: the hand-hand occlusion frames of seed 7, the wide turns of seed 9 and the fingers
# bent back of seed 10.
TRAIN_FOLDERS=("$WORK/sharpy-train4" "$WORK/sharpy-train5" "$WORK/sharpy-train6" "$WORK/sharpy-train7"
               "$WORK/sharpy-train7" "$WORK/sharpy-train8" "$WORK/sharpy-train9" "$WORK/sharpy-train9"
               "$WORK/sharpy-train10" "$WORK/sharpy-train10")
