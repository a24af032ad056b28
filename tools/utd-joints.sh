#!/usr/bin/env bash
# Joints on real people: the shipped model and the pose stage on ../shared/real/utd-dev (317
# Kinect v1 frames of four subjects, the Kinect SDK's skeleton on each), scored with its
# score.py, in both output conventions:
#   - mesh: the project's own joints;
#   - kinect-sdk: crates/pose/data/kinect-sdk.json, refitted here on all four subjects (the
#     command that fitted it is stored in it; `git diff` shows whether it changed), and, as the
#     honest figure, fitted on three subjects and scored on the fourth, for each subject.
# Writes OUT/{mesh,sdk,cv1..cv4}.poses.json with their .summary.json and OUT/report.md (per
# joint, per subject, per action), and OUT/sheet.png (skeletons over the frames; UTD is for
# research use only, so the sheet stays out of the repository). About 2 minutes on 2 cores.
#   tools/utd-joints.sh OUT
set -euo pipefail
out=${1:?usage: tools/utd-joints.sh OUT}
cd "$(dirname "$0")/.."
bin=${BIN:-target/release}
[ -n "${BIN:-}" ] || cargo build --release -q --bin pose
utd=${REAL:-../shared/real}/utd-dev
k=285.63,285.63,159,120
mkdir -p "$out"
"$bin/pose" estimate --input "$utd/png16" --intrinsics $k --out "$out/mesh.poses.json"
masks="$out/mesh.poses.masks/predictions.h5"
python3 "$utd/score.py" "$out/mesh.poses.json" --quiet
"$bin/pose" convention --poses "$out/mesh.poses.json" --truth "$utd/truth.json" \
  --out crates/pose/data/kinect-sdk.json
for s in 1 2 3 4; do
  rest=$(printf '%s\n' 1 2 3 4 | grep -vx "$s" | paste -sd,)
  "$bin/pose" convention --poses "$out/mesh.poses.json" --truth "$utd/truth.json" \
    --subjects "$rest" --out "$out/cv$s.json" > /dev/null
  "$bin/pose" estimate --input "$utd/png16" --pred "$masks" --intrinsics $k \
    --joints "$out/cv$s.json" --out "$out/cv$s.poses.json" 2> /dev/null
  python3 "$utd/score.py" "$out/cv$s.poses.json" --quiet
done
"$bin/pose" estimate --input "$utd/png16" --pred "$masks" --intrinsics $k \
  --joints crates/pose/data/kinect-sdk.json \
  --out "$out/sdk.poses.json" 2> /dev/null
python3 "$utd/score.py" "$out/sdk.poses.json" --quiet
python3 tools/utd-report.py "$utd" "$out"
