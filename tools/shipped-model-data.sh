#!/usr/bin/env bash
# Generates the training and validation data of the shipped model (assets/models/), 640×480,
# with the seeds recorded here. Usage: tools/shipped-model-data.sh OUT_DIR [1|2|3]
#   stage 1: the first 5 epochs (room presets as of commit 32a78d5: random poses, one person
#            or scattered people; sets 1–4 are unchanged since).
#   stage 2: fine-tuning data (standing poses, groups of up to five, edge bands, softer
#            grazing dropout), as of commit 04b5f58.
#   stage 3: the same with loose clothing on 80 % of people, as of commit 5bdfe2f (since then
#            a group member who finds no room beside its neighbour stands elsewhere).
#   stage 5 E: fresh data for epoch E alone (E = 15, 16, ...): every epoch of stage 5 trains on
#            samples it has never seen, of all seven presets, as of commit e26fb3d.
#   stage 6 E: the same for the 320×240 fine-tuning epochs (E = 21, 22, ...), half as many
#            samples per epoch (an epoch at twice the resolution costs four times as much).
#   stage 10: fresh data of the same generator for stage 10's two epochs.
#   stage 11: fresh data of the same generator for stage 11's epochs, and stage 9's
#            held-out validation files.
#   stage 12: fresh data of the same generator for stage 12's epochs, twice stage 11's rooms.
#   stage 13: the same amount again, of new seeds, for stage 13's epochs.
#   stage 9: furnished rooms (scene/furniture, 30 % of room frames with nobody in them), as of
#            commit c90ce1e, with held-out validation files of other seeds.
set -euo pipefail
out=${1:?usage: tools/shipped-model-data.sh OUT_DIR [1|2|3|5 EPOCH|6 EPOCH|9|10|11|12|13]}
stage=${2:-3}
gen=${RAYCAST_GEN:-target/release/raycast-gen}
mkdir -p "$out"
run() { # prefix set:n:seed ...
  local prefix=$1; shift
  for spec in "$@"; do
    IFS=: read -r set n seed <<<"$spec"
    "$gen" --set "$set" --n "$n" --seed "$seed" --out "$out/$prefix-$set.h5" --resume
  done
}
if [ "$stage" = 1 ]; then
  run train room:4000:1000 room-people:4000:2000 room-tof:1500:3000 1:800:4000 2:800:5000 3:400:6000 4:400:7000
  run val room:200:91000 room-people:200:92000 room-tof:100:93000 1:200:94000 2:200:95000 3:100:96000 4:100:97000
elif [ "$stage" = 2 ]; then
  run train2 room-people:4000:12000 room:3000:11000 room-tof:1000:13000
  run val2 room-people:200:92100 room:200:91100 room-tof:100:93100
elif [ "$stage" = 5 ]; then
  e=${3:?stage 5 needs the epoch}
  b=$((e * 1000))
  run "train5-e$e" room-people:4000:$((b + 100)) room:3000:$((b + 200)) room-tof:1000:$((b + 300)) \
    1:800:$((b + 400)) 2:800:$((b + 500)) 3:400:$((b + 600)) 4:400:$((b + 700))
elif [ "$stage" = 6 ]; then
  e=${3:?stage 6 needs the epoch}
  b=$((e * 1000))
  run "train6-e$e" room-people:2000:$((b + 100)) room:1500:$((b + 200)) room-tof:500:$((b + 300)) \
    1:400:$((b + 400)) 2:400:$((b + 500)) 3:200:$((b + 600)) 4:200:$((b + 700))
elif [ "$stage" = 9 ]; then
  run train9 room-people:1200:190100 room:1200:190200 room-tof:400:190300 \
    1:300:190400 2:300:190500 3:150:190600 4:150:190700
  run val9 room:200:191200 room-people:200:191100 1:200:191400 2:200:191500
elif [ "$stage" = 10 ]; then
  run train10 room-people:800:200100 room:800:200200 1:200:200400 2:200:200500 3:100:200600 \
    4:100:200700
elif [ "$stage" = 11 ]; then
  run train11 room-people:800:210100 room:800:210200 room-tof:200:210300 1:200:210400 \
    2:200:210500 3:100:210600 4:100:210700
  run val9 room:200:191200 room-people:200:191100 1:200:191400 2:200:191500
elif [ "$stage" = 12 ]; then
  run train12 room-people:1600:220100 room:1600:220200 room-tof:300:220300 1:200:220400 \
    2:200:220500 3:100:220600 4:100:220700
elif [ "$stage" = 13 ]; then
  run train13 room-people:1600:240100 room:1600:240200 room-tof:300:240300 1:200:240400 \
    2:200:240500 3:100:240600 4:100:240700
else
  run train3 room-people:4000:22000 room:3000:21000 room-tof:1000:23000
  run val3 room-people:200:92200 room:200:91200 room-tof:100:93200
fi
