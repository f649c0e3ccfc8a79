#!/usr/bin/env bash
# The detector follower from nothing: its recordings, the detector's training, its figures, and the follower
# it makes on the tuning seed. Every step resumes: run it again after an interruption and it continues
# (a recording continues its file, the training its run folder; a finished step is skipped).
#
#   bash examples/detector_follower.sh [FOLDER]        # default runs/detector-follower
#
# Seeds: 500 the training recordings, 501 the held-out ones, 1000 the tuning seed (docs/worlds.md).
# About 10 min of recordings and 16-52 min of training on 2 cores (docs/training.md, "The robot detector").
# EPISODES, SECONDS_EACH, EPOCHS and TRACK_EPISODES make it smaller, as a smoke test does.
set -euo pipefail
folder=${1:-runs/detector-follower}
episodes=${EPISODES:-24}
held_out=$(( (episodes + 3) / 4 ))
seconds=${SECONDS_EACH:-60}  # SECONDS is bash's own clock
mkdir -p "$folder"
worlds="empty single distracted ambiguous"
for w in $worlds; do
  deeptrack collect --mode continuous --world "$w" --episodes "$episodes" --seconds "$seconds" --seed 500 \
    --workers 2 --out "$folder/train_$w.h5"
  deeptrack collect --mode continuous --world "$w" --episodes "$held_out" --seconds "$seconds" --seed 501 \
    --workers 2 --out "$folder/test_$w.h5"
done
train=$(for w in $worlds; do printf '%s,' "$folder/train_$w.h5"; done)
test=$(for w in $worlds; do printf '%s,' "$folder/test_$w.h5"; done)
resume=()
[ -f "$folder/detector/config.json" ] && resume=(--resume)
deeptrack train --preset detector --data "${train%,}" --frame-step 2 --val-positions $(( episodes - 1 )) \
  ${EPOCHS:+--epochs "$EPOCHS"} --out "$folder/detector" "${resume[@]}"
deeptrack evaluate --model "$folder/detector/weights/best.pt" --data "${test%,}" --json "$folder/evaluate.json"
track_resume=()
[ -f "$folder/follow/config.json" ] && track_resume=(--resume)
deeptrack track --mode continuous --world ambiguous --policies detector-follower,expert \
  --model "$folder/detector/weights/best.pt" --episodes "${TRACK_EPISODES:-12}" --seconds "$seconds" --seed 1000 \
  --workers 2 --out "$folder/follow" "${track_resume[@]}"
