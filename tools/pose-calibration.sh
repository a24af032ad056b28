#!/usr/bin/env bash
# Recomputes the pose stage's measured constants (crates/pose/src/joints/constants.rs: the
# surface fit's residual offsets and the limb centres' shares) from seeded calibration files:
# ground-truth masks of sets 1 and 2, `room` and `room-people`, and the shipped model's masks of
# the last three. Prints the table's lines that differ from the build's and writes the new table
# to DIR/constants.rs. About 5 minutes on a 2-core machine (generation 40 s, prediction 170 s,
# measuring 60 s).
#   tools/pose-calibration.sh DIR
set -euo pipefail
dir=${1:?usage: tools/pose-calibration.sh DIR}
cd "$(dirname "$0")/.."
cargo build --release -q --bin raycast-gen --bin fcn --bin pose
bin=target/release
mkdir -p "$dir"
gen() { [ -e "$dir/$2.h5" ] || "$bin/raycast-gen" --set "$1" --seed "$3" --n "$4" --out "$dir/$2.h5"; }
gen 1 set1 4000 800
gen 2 set2 5000 800
gen room room 78000 400
gen room-people room-people 88000 400
for f in set2 room room-people; do
  [ -e "$dir/$f-pred.h5" ] || "$bin/fcn" predict --data "$dir/$f.h5" --out "$dir/$f-pred.h5"
done
"$bin/pose" calibrate --out "$dir/constants.rs" \
  --row "$dir/set1.h5" "$dir/set2.h5" "$dir/room.h5" "$dir/room-people.h5" \
  "$dir/set2.h5:$dir/set2-pred.h5" "$dir/room.h5:$dir/room-pred.h5" \
  "$dir/room-people.h5:$dir/room-people-pred.h5"
