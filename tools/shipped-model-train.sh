#!/usr/bin/env bash
# Trains the shipped model (assets/models/room-skip) on the data of tools/shipped-model-data.sh.
# Usage: tools/shipped-model-train.sh DATA_DIR OUT_DIR [--resume]
set -euo pipefail
data=${1:?usage: tools/shipped-model-train.sh DATA_DIR OUT_DIR [--resume]}
out=${2:?usage: tools/shipped-model-train.sh DATA_DIR OUT_DIR [--resume]}
shift 2
fcn=${FCN:-target/release/fcn}
"$fcn" train \
  --data "$data"/train-room.h5 "$data"/train-room-people.h5 "$data"/train-room-tof.h5 \
         "$data"/train-1.h5 "$data"/train-2.h5 "$data"/train-3.h5 "$data"/train-4.h5 \
  --val-data "$data"/val-room.h5 "$data"/val-room-people.h5 \
  --arch skip --optimiser adamw --class-weights person-balanced \
  --epochs 5 --batch 8 --scale 0.25 --seed 0 --out "$out" "$@"
