#!/usr/bin/env bash
# The whole frame path at camera rate: `pose bench` (read the file -> network -> people, part
# fits and joints -> write the poses as JSON, per-stage medians) on a 640×480 real frame, at
# 1 and 2 threads (RAYON_NUM_THREADS), with and without the mirror pass, one after the other.
# A camera delivers a frame every 33 ms.
#   tools/frame-path-bench.sh [REPEAT]   (default 30; builds the release binary)
# Frames: rooms-dev 0004 (a 16-bit PNG, a person before a wall) and five_people.pcd (a
# binary_compressed PCD of five people, whose intrinsics are fitted to its points on reading).
set -euo pipefail
repeat=${1:-30}
cd "$(dirname "$0")/.."
bin=${BIN:-target/release}
[ -n "${BIN:-}" ] || cargo build --release -q --bin pose
real=${REAL:-../shared/real}
frames=("$real/rooms-dev/png16/0004.png --intrinsics 525,525,319.5,239.5" "$real/five_people.pcd")
for f in "${frames[@]}"; do
  for t in 1 2; do
    for m in "--no-mirror" ""; do
      if [ -n "$m" ]; then mirror=off; else mirror=on; fi
      echo "== ${f%% *}, RAYON_NUM_THREADS=$t, mirror $mirror"
      # shellcheck disable=SC2086
      RAYON_NUM_THREADS=$t "$bin/pose" bench --input $f --repeat "$repeat" $m
    done
  done
done
