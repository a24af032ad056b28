#!/usr/bin/env bash
# Scores a model on the real frames kept beside the repository (../shared/real/), split into a
# SELECT half (for choosing a checkpoint) and a REPORT half (for the figures):
#   - rooms-dev people-free frames: the share of valid pixels labelled as a body part
#       select: 0000 (Redwood), 0002 (SUN), 0005, 0006 (NYU)
#       report: 0003 (NYU basement), 0007, 0008, 0009 (NYU living rooms)
#       (0001, 0010, 0011, 0012 are the TUM and rtabmap frames a shipped model may train on;
#        0004 shows a person and is reported apart)
#   - utd-dev (every nonzero pixel is a person): recall, the share of them labelled as a body
#       part; select: frames 0000-0158, report: 0159-0316
#   - five_people.pcd: person IoU / precision / recall against the standing mask of
#       tests/real_frame.rs, and the number of people `pose estimate` finds.
#   tools/real-frames-eval.sh MODEL_DIR|shipped OUT_DIR
set -euo pipefail
model=${1:?usage: tools/real-frames-eval.sh MODEL_DIR|shipped OUT_DIR}
out=${2:?usage: tools/real-frames-eval.sh MODEL_DIR|shipped OUT_DIR}
cd "$(dirname "$0")/.."
real=${REAL:-../shared/real}
bin=${BIN:-target/release}
# Flags for fcn predict and pose estimate (e.g. --body-check).
read -r -a extra <<<"${FLAGS:-}"
mflag=(); [ "$model" = shipped ] || mflag=(--model "$model")
mkdir -p "$out"
"$real/rooms-dev/run_empty.sh" "$bin/fcn" "$real/rooms-dev" "$out/rooms" "${mflag[@]}" "${extra[@]}" > "$out/rooms.txt"
"$bin/fcn" predict --input "$real/utd-dev/png16" --intrinsics 285.63,285.63,159,120 \
  --out "$out/utd" --force "${mflag[@]}" "${extra[@]}" > "$out/utd.log" 2>&1
"$bin/pose" estimate --input "$real/five_people.pcd" --out "$out/five.json" "${mflag[@]}" "${extra[@]}" > "$out/five.log" 2>&1
# The IoU example, built once ($bin/ground_mask_score where a build is kept there).
score=$bin/ground_mask_score
[ -x "$score" ] || { cargo build -q --release -p fcn --example ground_mask_score; score=target/release/examples/ground_mask_score; }
"$score" "$real/five_people.pcd" -0.0103586,0.997011,0.0765573,-1.26614 3.6 "$model" > "$out/five_iou.txt"
python3 - "$real" "$out" <<'PY'
import glob, json, os, sys
import numpy as np
from PIL import Image
real, out = sys.argv[1:3]
select = {'0000', '0002', '0005', '0006'}
report = {'0003', '0007', '0008', '0009'}
rooms = json.load(open(f'{out}/rooms/empty_summary.json'))['frames']
share = {r['frame'][:4]: r['share'] for r in rooms}
def line(names):
    v = [share[n] for n in sorted(names)]
    return ' '.join(f'{n}:{share[n]*100:.2f}' for n in sorted(names)) + f'  mean {np.mean(v)*100:.2f} %, over 1 %: {sum(x > 0.01 for x in v)}/{len(v)}'
res = {'rooms_select': float(np.mean([share[n] for n in select])),
       'rooms_report': float(np.mean([share[n] for n in report])),
       'rooms_training_frames': {n: share[n] for n in ('0001', '0010', '0011', '0012')},
       'room_0004_person': share['0004']}
rec = []
for png in sorted(glob.glob(f'{real}/utd-dev/png16/*.png')):
    n = os.path.basename(png)[:-4]
    d = np.array(Image.open(png)) > 0
    c = np.array(Image.open(f'{out}/utd/{n}.classes.png')) > 0
    rec.append((int(n), (c & d).sum() / max(d.sum(), 1)))
sel = [r for i, r in rec if i <= 158]; rep = [r for i, r in rec if i > 158]
res['utd_recall_select'] = float(np.mean(sel)); res['utd_recall_report'] = float(np.mean(rep))
five = json.load(open(f'{out}/five.json'))
res['five_people_found'] = len(five['samples'][0]['people'])
res['five_iou'] = open(f'{out}/five_iou.txt').read().strip()
json.dump(res, open(f'{out}/summary.json', 'w'), indent=1)
print('rooms-dev people-free, share called person (select):', line(select))
print('rooms-dev people-free, share called person (report):', line(report))
print('rooms-dev training-licensed frames:', line({'0001', '0010', '0011', '0012'}))
print(f"rooms-dev 0004 (a person): {share['0004']*100:.2f} % of valid pixels called person")
print(f"utd-dev recall (select / report): {res['utd_recall_select']*100:.1f} / {res['utd_recall_report']*100:.1f} %")
print('five_people.pcd:', res['five_iou'], '| people found:', res['five_people_found'])
PY
