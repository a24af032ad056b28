#!/usr/bin/env bash
# Trains the shipped model (assets/models/room-skip) on the data of tools/shipped-model-data.sh.
# Usage: tools/shipped-model-train.sh DATA_DIR OUT_DIR [1|2|3|4|5 EPOCH|6 EPOCH|7 EPOCH|8 EPOCH]
#   stage 1: 5 epochs from scratch on the stage-1 data (65 min on 2 CPU cores).
#   stage 2: continues OUT_DIR (the stage-1 checkpoint) on the stage-2 data plus sets 1–4 at
#            half the learning rate, keeping every epoch in OUT_DIR/epoch-N (epochs 6–7).
#   stage 3: continues it on the stage-3 data (clothed people) plus sets 1–4 (epochs 8–10).
#   stage 4: the same data at 2e-4 (epochs 11–12).
#   stage 5 E: one epoch (E = 15, 16, ...) on the fresh data of `shipped-model-data.sh DIR 5 E`,
#            half of it mirrored (--mirror), 2e-4 up to epoch 18 and 1e-4 after,
#            continuing epoch E-1 (the first continues epoch 14, see the model's README).
#   stage 6 E: one epoch (E = 21, 22, ...) at --scale 0.5 (320×240 network input) on the
#            fresh data of `shipped-model-data.sh DIR 6 E`, 2e-4 for the first two, 1e-4 after,
#            continuing epoch E-1 (the first continues stage 5's epoch 20).
#   stage 7 E: one epoch (E = 24, 25, ...) like stage 5 (fresh data of
#            `shipped-model-data.sh DIR 5 E`, mirrored) at 5e-5, continuing epoch E-1
#            (the first continues stage 5's epoch 23).
#   stage 8 E: one epoch (E = 24, 25, 26) at 5e-5 on the fresh data of
#            `shipped-model-data.sh DIR 5 $((E + 4))` (seeds no epoch saw before), made by the
#            generator with bare hands (commit 3e9943f), mirrored, validated on the stage-3
#            validation files made by that generator; continuing epoch E-1, the first from a
#            copy of the epoch-23 model directory (no optimiser state: AdamW's moments start
#            afresh). Epoch 26 was shipped until stage 9.
#   stage 9: `fcn adapt` from epoch 26 (the embedded model) with the rooms-dev frames whose
#            licence allows training (TUM 0001, 0010: CC BY 4.0; rtabmap 0011, 0012:
#            BSD-3-Clause) as the room: 480 augmented negatives and 480 composites with
#            generated people, beside the stage-9 data of `shipped-model-data.sh DIR 9`; four
#            epochs (27-30) at 1e-4, each kept in OUT_DIR/epoch-N. An epoch is chosen with
#            tools/real-frames-eval.sh on its SELECT frames, and reported on the others.
#   stage 10 E DIR9: two more epochs through `fcn adapt` from epoch E of stage 9 in DIR9,
#            at 5e-5, with four times the composites (960) to 240 negatives beside the
#            stage-10 data: stage 9 had made the model shy of real people.
#   stage 11 E DIR9: two epochs through `fcn adapt` from epoch E of stage 9 in DIR9, at 5e-5,
#            with 480 composites and 480 cutouts (generated people with no background: stage
#            9 had dropped the shins and feet of real frames whose background was removed)
#            to 240 negatives, beside the stage-11 data.
#   stage 12 E DIR11: four epochs through `fcn adapt` from epoch E of stage 11 in DIR11, at
#            5e-5, with stage 11's real-room mix beside twice its generated rooms (the
#            stage-12 data): the furnished generated rooms were the weakest held-out rows.
#   stage 13 E DIR12: three more epochs the same way from epoch E of stage 12 in DIR12, on
#            the fresh stage-13 data.
set -euo pipefail
usage="usage: tools/shipped-model-train.sh DATA_DIR OUT_DIR [1|2|3|4|5 EPOCH|6 EPOCH|7 EPOCH|8 EPOCH|9|10 EPOCH DIR9|11 EPOCH DIR9|12 EPOCH DIR11|13 EPOCH DIR12]"
data=${1:?$usage}
out=${2:?$usage}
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
elif [ "$stage" = 5 ] || [ "$stage" = 7 ] || [ "$stage" = 8 ]; then
  e=${4:?stage $stage needs the epoch}
  lr=2e-4
  [ "$e" -gt 18 ] && lr=1e-4
  [ "$stage" != 5 ] && lr=5e-5
  d="$data/train5-e$e"
  # Stage 8 branches from epoch 23 again, on the data of epochs no run has used.
  [ "$stage" = 8 ] && d="$data/train5-e$((e + 4))"
  "$fcn" train --resume --keep-epochs --mirror --epochs "$e" --lr $lr \
    --data "$d"-room-people.h5 "$d"-room.h5 "$d"-room-tof.h5 "$d"-1.h5 "$d"-2.h5 "$d"-3.h5 "$d"-4.h5 \
    --val-data "$data"/val3-room.h5 "$data"/val3-room-people.h5 \
    --arch skip --out "$out"
elif [ "$stage" = 9 ]; then
  rooms=${REAL:-../shared/real}/rooms-dev/png16
  d="$data/train9"
  "$fcn" adapt --input "$rooms"/0001.png "$rooms"/0010.png "$rooms"/0011.png "$rooms"/0012.png \
    --test "$rooms"/0000.png "$rooms"/0002.png --intrinsics 525,525,319.5,239.5 \
    --negatives 480 --composites 480 --generated 0 --seed 9 \
    --train-with "$d"-room-people.h5 "$d"-room.h5 "$d"-room-tof.h5 "$d"-1.h5 "$d"-2.h5 "$d"-3.h5 "$d"-4.h5 \
    --epochs 4 --lr 1e-4 --keep-epochs --out "$out" --force
elif [ "$stage" = 10 ] || [ "$stage" = 11 ] || [ "$stage" = 12 ] || [ "$stage" = 13 ]; then
  e=${4:?stage $stage needs the epoch it continues}
  rooms=${REAL:-../shared/real}/rooms-dev/png16
  d="$data/train$stage"
  if [ "$stage" = 10 ]; then
    mix=(--composites 960) sets=(room-people room 1 2 3 4)
  else
    mix=(--composites 480 --cutouts 480) sets=(room-people room room-tof 1 2 3 4)
  fi
  epochs=2
  [ "$stage" = 12 ] && epochs=4
  [ "$stage" = 13 ] && epochs=3
  train_with=()
  for s in "${sets[@]}"; do train_with+=("$d-$s.h5"); done
  "$fcn" adapt --model "${5:?stage $stage needs the output directory of the stage it continues}/epoch-$e" \
    --input "$rooms"/0001.png "$rooms"/0010.png "$rooms"/0011.png "$rooms"/0012.png \
    --test "$rooms"/0000.png "$rooms"/0002.png --intrinsics 525,525,319.5,239.5 \
    --negatives 240 "${mix[@]}" --generated 0 --seed "$stage" --train-with "${train_with[@]}" \
    --epochs "$epochs" --lr 5e-5 --keep-epochs --out "$out" --force
elif [ "$stage" = 6 ]; then
  e=${4:?stage 6 needs the epoch}
  lr=2e-4
  [ "$e" -gt 22 ] && lr=1e-4
  d="$data/train6-e$e"
  "$fcn" train --resume --keep-epochs --mirror --epochs "$e" --lr $lr --scale 0.5 \
    --data "$d"-room-people.h5 "$d"-room.h5 "$d"-room-tof.h5 "$d"-1.h5 "$d"-2.h5 "$d"-3.h5 "$d"-4.h5 \
    --val-data "$data"/val3-room.h5 "$data"/val3-room-people.h5 \
    --arch skip --out "$out"
else
  epochs=10 lr=5e-4
  [ "$stage" = 4 ] && epochs=12 lr=2e-4
  "$fcn" train --resume --keep-epochs --epochs $epochs --lr $lr \
    --data "$data"/train3-room-people.h5 "$data"/train3-room.h5 "$data"/train3-room-tof.h5 "${thesis[@]}" \
    --val-data "$data"/val3-room.h5 "$data"/val3-room-people.h5 \
    --arch skip --out "$out"
fi
