#!/usr/bin/env bash
# Trains the shipped model (assets/models/room-skip) on the data of tools/shipped-model-data.sh.
# Usage: tools/shipped-model-train.sh DATA_DIR OUT_DIR [1|2|3|4]
#   stage 1: 5 epochs from scratch on the stage-1 data (65 min on 2 CPU cores).
#   stage 2: continues OUT_DIR (the stage-1 checkpoint) on the stage-2 data plus sets 1–4 at
#            half the learning rate, keeping every epoch in OUT_DIR/epoch-N (epochs 6–7).
#   stage 3: continues it on the stage-3 data (clothed people) plus sets 1–4 (epochs 8–10).
#   stage 4: the same data at 2e-4 (epochs 11–12).
set -euo pipefail
data=${1:?usage: tools/shipped-model-train.sh DATA_DIR OUT_DIR [1|2|3|4]}
out=${2:?usage: tools/shipped-model-train.sh DATA_DIR OUT_DIR [1|2|3|4]}
stage=${3:-3}
fcn=${FCN:-target/release/fcn}
thesis=("$data"/train-1.h5 "$data"/train-2.h5 "$data"/train-3.h5 "$data"/train-4.h5)
if [ "$stage" = 1 ]; then
  "$fcn" train \
    --data "$data"/train-room.h5 "$data"/train-room-people.h5 "$data"/train-room-tof.h5 "${thesis[@]}" \
    --val-data "$data"/val-room.h5 "$data"/val-room-people.h5 \
    --arch skip --optimiser adamw --class-weights person-balanced \
    --epochs 5 --batch 8 --scale 0.25 --seed 0 --out "$out"
elif [ "$stage" = 2 ]; then
  "$fcn" train --resume --keep-epochs --epochs 7 --lr 5e-4 \
    --data "$data"/train2-room-people.h5 "$data"/train2-room.h5 "$data"/train2-room-tof.h5 "${thesis[@]}" \
    --val-data "$data"/val2-room.h5 "$data"/val2-room-people.h5 \
    --arch skip --out "$out"
else
  epochs=10 lr=5e-4
  [ "$stage" = 4 ] && epochs=12 lr=2e-4
  "$fcn" train --resume --keep-epochs --epochs $epochs --lr $lr \
    --data "$data"/train3-room-people.h5 "$data"/train3-room.h5 "$data"/train3-room-tof.h5 "${thesis[@]}" \
    --val-data "$data"/val3-room.h5 "$data"/val3-room-people.h5 \
    --arch skip --out "$out"
fi
