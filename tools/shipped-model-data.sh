#!/usr/bin/env bash
# Generates the training and validation data of the shipped model (assets/models/), 640×480,
# with the seeds recorded here. Usage: tools/shipped-model-data.sh OUT_DIR
set -euo pipefail
out=${1:?usage: tools/shipped-model-data.sh OUT_DIR}
gen=${RAYCAST_GEN:-target/release/raycast-gen}
mkdir -p "$out"
# set, samples, seed: training
for spec in room:4000:1000 room-people:4000:2000 room-tof:1500:3000 1:800:4000 2:800:5000 3:400:6000 4:400:7000; do
  IFS=: read -r set n seed <<<"$spec"
  "$gen" --set "$set" --n "$n" --seed "$seed" --out "$out/train-$set.h5" --resume
done
# validation: other seeds
for spec in room:200:91000 room-people:200:92000 room-tof:100:93000 1:200:94000 2:200:95000 3:100:96000 4:100:97000; do
  IFS=: read -r set n seed <<<"$spec"
  "$gen" --set "$set" --n "$n" --seed "$seed" --out "$out/val-$set.h5" --resume
done
