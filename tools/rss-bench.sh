#!/usr/bin/env bash
# Peak memory over long folders: `fcn predict --input` and `pose estimate --input` on folders
# of N frames (the 317 UTD-MHAD frames of ../shared/real/utd-dev halved to 160×120, repeated
# by hard links, so a folder of 10,000 costs no disk beyond the outputs), each run under
# /usr/bin/time; prints each run's peak RSS and its ratio to the first N's. The outputs of a
# 10,000-frame run take about 2 GB (per-frame PNGs and PLY clouds) in OUT.
#   tools/rss-bench.sh OUT [N ...]        (default N: 100 10000; numpy and pillow)
set -euo pipefail
out=${1:?usage: tools/rss-bench.sh OUT [N ...]}
shift
if [ $# -gt 0 ]; then counts=("$@"); else counts=(100 10000); fi
cd "$(dirname "$0")/.."
bin=${BIN:-target/release}
[ -n "${BIN:-}" ] || cargo build --release -q --bin fcn --bin pose
utd=${REAL:-../shared/real}/utd-dev/png16
k=142.8,142.8,79.5,59.75
mkdir -p "$out/src"
python3 - "$utd" "$out/src" <<'PY'
import glob, os, sys
import numpy as np
from PIL import Image
src, dst = sys.argv[1:3]
for i, f in enumerate(sorted(glob.glob(f'{src}/*.png'))):
    Image.fromarray(np.array(Image.open(f))[::2, ::2].copy()).save(f'{dst}/{i:04d}.png')
PY
n_src=$(ls "$out/src" | wc -l)
declare -A first
for n in "${counts[@]}"; do
  d="$out/in$n"
  rm -rf "$d" "$out/pred$n" "$out/poses$n.json" "$out/poses$n.masks"
  mkdir -p "$d"
  for ((i = 0; i < n; i++)); do
    ln -f "$out/src/$(printf %04d $((i % n_src))).png" "$d/$(printf %06d $i).png"
  done
  for tool in fcn pose; do
    if [ $tool = fcn ]; then
      cmd=("$bin/fcn" predict --input "$d" --intrinsics $k --out "$out/pred$n")
    else
      cmd=("$bin/pose" estimate --input "$d" --intrinsics $k --out "$out/poses$n.json")
    fi
    /usr/bin/time -f %M -o "$out/$tool$n.rss" "${cmd[@]}" > "$out/$tool$n.log" 2>&1
    kb=$(cat "$out/$tool$n.rss")
    rm -rf "$out/pred$n" "$out/poses$n.masks"
    [ -n "${first[$tool]:-}" ] || first[$tool]=$kb
    echo "$tool, $n frames: peak RSS $((kb / 1024)) MiB ($(python3 -c "print(f'{$kb / ${first[$tool]}:.3f}')")× the first count's)"
  done
done
