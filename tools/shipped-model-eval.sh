#!/usr/bin/env bash
# Evaluates a model on the validation files of tools/shipped-model-data.sh and prints the
# README's table (per-class accuracy and IoU per preset): the room presets' stage-3 validation
# files (val3-*) and sets 1–4 (val-*), counted on the pixels with a reading (`fcn eval`), with
# `fcn eval`'s default mirror averaging (FCN_EVAL_ARGS=--no-mirror for one network pass).
# Usage: tools/shipped-model-eval.sh DATA_DIR [MODEL_DIR]
set -euo pipefail
data=${1:?usage: tools/shipped-model-eval.sh DATA_DIR [MODEL_DIR]}
fcn=${FCN:-target/release/fcn}
model=()
[ $# -ge 2 ] && model=(--model "$2")
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for set in room room-people room-tof 1 2 3 4; do
  file="$data/val-$set.h5"
  case $set in room*) file="$data/val3-$set.h5" ;; esac
  "$fcn" eval "${model[@]}" ${FCN_EVAL_ARGS:-} --data "$file" --confusion "$tmp/$set" --json > "$tmp/$set.json"
done
python3 - "$tmp" <<'PY'
import json, sys, os
d = sys.argv[1]
sets = ["room", "room-people", "room-tof", "1", "2", "3", "4"]
r = {s: json.load(open(os.path.join(d, s + ".json")))["metrics"] for s in sets}
order = [0, 1, 3, 5, 7, 9, 11, 2, 4, 6, 8, 10, 12]
names = ["Non Person", "Head Left", "Head Right", "Torso Left", "Torso Right", "Upper Arm Left",
         "Upper Arm Right", "Lower Arm Left", "Lower Arm Right", "Upper Leg Left", "Upper Leg Right",
         "Lower Leg Left", "Lower Leg Right"]
f = lambda v: "—" if v is None else f"{100 * v:.1f}"
print("| class (accuracy / IoU %) | " + " | ".join(("set " + s) if s.isdigit() else f"`{s}`" for s in sets) + " |")
print("|---" * (len(sets) + 1) + "|")
for c in order:
    print(f"| {names[c]} | " + " | ".join(f"{f(r[s]['class_accuracy'][c])} / {f(r[s]['iou'][c])}" for s in sets) + " |")
for key, label in [("pixel_accuracy", "pixel accuracy"), ("mean_class_accuracy", "**mean class accuracy**"),
                   ("mean_iou", "mean IoU"), ("person_iou", "**person IoU**")]:
    print(f"| {label} | " + " | ".join(f(r[s][key]) for s in sets) + " |")
# Pixels without a sensor reading are left out of every figure above (fcn eval's rule).
share = lambda m: m["no_reading_pixels"] / (m["pixels"] + m["no_reading_pixels"])
print("| pixels without a reading (left out) | " + " | ".join(f(share(r[s])) for s in sets) + " |")
PY
