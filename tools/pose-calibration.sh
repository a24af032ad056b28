#!/usr/bin/env bash
# Recomputes the pose stage's measured constants (crates/pose/src/joints/constants.rs: the
# surface fit's residual offsets and the limb centres' shares) from seeded calibration files:
# ground-truth masks of sets 1 and 2, `room` and `room-people`, and the shipped model's masks of
# the last three. Prints the table's lines that differ from the build's, writes the new table
# to DIR/constants.rs and exits 1 when it differs from the committed one (CI runs it so).
# About 3 minutes on a 2-core machine (generation 80 s, prediction 50 s, measuring 30 s), with
# the binaries of BIN (default: a release build made here).
#   tools/pose-calibration.sh DIR [BIN]
set -euo pipefail
dir=${1:?usage: tools/pose-calibration.sh DIR [BIN]}
cd "$(dirname "$0")/.."
bin=${2:-}
if [ -z "$bin" ]; then
  cargo build --release -q --bin raycast-gen --bin fcn --bin pose
  bin=target/release
fi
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
if ! cmp -s "$dir/constants.rs" crates/pose/src/joints/constants.rs; then
  echo "error: the recomputed table differs from crates/pose/src/joints/constants.rs" >&2
  diff "$dir/constants.rs" crates/pose/src/joints/constants.rs >&2 || true
  exit 1
fi
echo "pose calibration: crates/pose/src/joints/constants.rs reproduced exactly"
