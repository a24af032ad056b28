#!/usr/bin/env bash
# What makes a room preset hard for the pose stage: generates the preset, then the same preset
# with one thing taken away at a time (the sensor's noise, loose clothing, furniture, the edge
# cut, the tilted camera, the standing poses), then with all of those away at once, and prints
# for each the pose scores on ground-truth masks (median centre error, joint mean AP at 0.1 m)
# and, with PRED=1, on the masks of the shipped model (`fcn predict`, mirror-averaged).
# Every variant uses the same seed, so the rooms, bodies and views agree as far as the draws
# allow (a variant that draws less, e.g. no clothing, shifts the later draws).
# Usage: tools/room-ablation.sh OUT_DIR [N] [SEED] [PRESET]   (defaults: 1000 91200 room)
set -euo pipefail
out=${1:?usage: tools/room-ablation.sh OUT_DIR [N] [SEED] [PRESET]}
n=${2:-1000}
seed=${3:-91200}
preset=${4:-room}
gen=${RAYCAST_GEN:-target/release/raycast-gen}
pose=${POSE:-target/release/pose}
fcn=${FCN:-target/release/fcn}
mkdir -p "$out"

"$gen" --set "$preset" --print-config > "$out/base.toml"
"$gen" --set "$preset" --sensor ideal --print-config > "$out/ideal.toml"
# Each line: variant name, then sed edits of the preset's TOML (exact values, so a changed
# preset fails loudly below instead of silently testing nothing).
variants=(
  "no-clothing|s/^clothing_share = .*/clothing_share = 0.0/"
  "no-furniture|s/^furniture_count = .*/furniture_count = [0, 0]/"
  "no-edge-cut|s/^cut_share = .*/cut_share = 0.0/"
  "level-camera|s/^pitch_deg = \[-35.0, 10.0\]/pitch_deg = [0.0, 0.0]/;s/^height_m = .*/height_m = [1.0, 1.2]/"
  "random-poses|s/^standing_share = .*/standing_share = 0.0/"
)
all=""
for v in "${variants[@]}"; do
  name=${v%%|*}
  edit=${v#*|}
  if [ "$name" != random-poses ]; then all="$all;$edit"; fi
  sed "$edit" "$out/base.toml" > "$out/$name.toml"
  if cmp -s "$out/base.toml" "$out/$name.toml"; then
    echo "room-ablation: '$name' changed nothing in the $preset preset's TOML" >&2
    exit 1
  fi
done
sed "${all#;}" "$out/ideal.toml" > "$out/all-off.toml"

names=(base ideal no-clothing no-furniture no-edge-cut level-camera random-poses all-off)
printf '%-14s %12s %10s %8s' variant "centre mm" "joint AP" missing
[ "${PRED:-0}" = 1 ] && printf ' %16s %14s' "pred. centre mm" "pred. joint AP"
echo
for name in "${names[@]}"; do
  "$gen" --config "$out/$name.toml" --n "$n" --seed "$seed" --out "$out/$name.h5" --force > /dev/null 2>&1
  row=$("$pose" score --data "$out/$name.h5" --json 2>/dev/null \
    | python3 -c 'import json,sys; r=json.load(sys.stdin); o=r["overall"]; print("%12.1f %9.2f%% %8d" % (o["centre_median_mm"], 100*r["joint_map"], o["missing"]))')
  printf '%-14s %s' "$name" "$row"
  if [ "${PRED:-0}" = 1 ]; then
    "$fcn" predict --data "$out/$name.h5" --out "$out/$name.pred.h5" --force > /dev/null 2>&1
    "$pose" score --data "$out/$name.h5" --pred "$out/$name.pred.h5" --json 2>/dev/null \
      | python3 -c 'import json,sys; r=json.load(sys.stdin); print(" %16.1f %13.2f%%" % (r["overall"]["centre_median_mm"], 100*r["joint_map"]), end="")'
  fi
  echo
done
