#!/usr/bin/env python3
"""Tables and a picture of tools/utd-joints.sh's scores: OUT/report.md (within 0.1 m per joint,
per subject and per action, in the mesh and Kinect SDK conventions, and fitted on three
subjects and scored on the fourth) and OUT/sheet.png (the SDK's skeleton in green, the
project's in the SDK convention in red, over the depth of one frame per action).

usage: utd-report.py UTD_DIR OUT   (numpy and pillow)
"""
import json
import sys

import numpy as np
from PIL import Image, ImageDraw

# UTD-MHAD's 27 actions (Chen, Jafari, Kehtarnavaz, ICIP 2015), by number.
ACTIONS = [
    'right arm swipe to the left', 'right arm swipe to the right', 'right hand wave',
    'two hand front clap', 'right arm throw', 'cross arms in the chest', 'basketball shoot',
    'right hand draw x', 'right hand draw circle (clockwise)',
    'right hand draw circle (counter clockwise)', 'draw triangle', 'bowling (right hand)',
    'front boxing', 'baseball swing from right', 'tennis right hand forehand swing',
    'arm curl (two arms)', 'tennis serve', 'two hand push', 'right hand knock on door',
    'right hand catch an object', 'right hand pick up and throw', 'jogging in place',
    'walking in place', 'sit to stand', 'stand to sit', 'forward lunge (left foot forward)',
    'squat (two arms stretch out)',
]
BONES = [('head', 'neck'), ('neck', 'shoulder_left'), ('neck', 'shoulder_right'),
         ('shoulder_left', 'elbow_left'), ('elbow_left', 'wrist_left'),
         ('shoulder_right', 'elbow_right'), ('elbow_right', 'wrist_right'),
         ('neck', 'hip_left'), ('neck', 'hip_right'), ('hip_left', 'knee_left'),
         ('knee_left', 'ankle_left'), ('hip_right', 'knee_right'), ('knee_right', 'ankle_right')]


def pct(x):
    return f'{100 * x:.1f}'


def main():
    utd, out = sys.argv[1:3]
    truth = json.load(open(f'{utd}/truth.json'))
    mesh = json.load(open(f'{out}/mesh.poses.summary.json'))
    sdk = json.load(open(f'{out}/sdk.poses.summary.json'))
    cv = {s: json.load(open(f'{out}/cv{s}.poses.summary.json')) for s in '1234'}
    held = {s: cv[s]['within_10cm_by_subject'][s] for s in '1234'}
    lines = ['# Joints on real people: UTD-MHAD subjects 1-4 (tools/utd-joints.sh)', '',
             'Share of joints within 0.1 m of the Kinect SDK\'s (a missing joint is a miss).', '',
             '| | mesh convention | kinect-sdk, fitted on all four | kinect-sdk, fitted on the other three |',
             '|---|---|---|---|',
             f'| all frames | {pct(mesh["overall_within_10cm"])} % | {pct(sdk["overall_within_10cm"])} % '
             f'| {pct(np.mean(list(held.values())))} % (mean of the four held-out subjects) |']
    for s in '1234':
        lines.append(f'| subject {s} | {pct(mesh["within_10cm_by_subject"][s])} % '
                     f'| {pct(sdk["within_10cm_by_subject"][s])} % | {pct(held[s])} % |')
    lines += ['', '| joint | mesh: within 0.1 m, AP | kinect-sdk: within 0.1 m, AP | kinect-sdk: median error |',
              '|---|---|---|---|']
    for j, r in sdk['joints'].items():
        m = mesh['joints'][j]
        med = f'{r["median_mm"]:.0f} mm' if r['median_mm'] is not None else 'inf'
        lines.append(f'| {j} | {pct(m["within_10cm"])}, {pct(m["ap_10cm"])} % '
                     f'| {pct(r["within_10cm"])}, {pct(r["ap_10cm"])} % | {med} |')
    lines += ['', '| action | frames | mesh | kinect-sdk |', '|---|---|---|---|']
    count = {}
    for e in truth['entries']:
        count[e['action']] = count.get(e['action'], 0) + 1
    for a in sorted(count):
        lines.append(f'| {a}: {ACTIONS[a - 1]} | {count[a]} | {pct(mesh["within_10cm_by_action"][str(a)])} % '
                     f'| {pct(sdk["within_10cm_by_action"][str(a)])} % |')
    open(f'{out}/report.md', 'w').write('\n'.join(lines) + '\n')
    print(f'-> {out}/report.md')

    # One frame per action: the middle of its frames.
    poses = json.load(open(f'{out}/sdk.poses.json'))['samples']
    k = truth['intrinsics']
    pick = []
    for a in sorted(count):
        idx = [i for i, e in enumerate(truth['entries']) if e['action'] == a]
        pick.append(idx[len(idx) // 2])
    tiles = []
    for i in pick:
        e = truth['entries'][i]
        d = np.array(Image.open(f'{utd}/png16/{e["png"]}')).astype(np.float32)
        grey = np.where(d > 0, 255 - np.clip((d - 1500) / 2500 * 200, 0, 200), 0).astype(np.uint8)
        im = Image.fromarray(grey).convert('RGB')
        dr = ImageDraw.Draw(im)

        def px(p):
            return (k[0] * p[0] / p[2] + k[2], k[1] * p[1] / p[2] + k[3])

        def skeleton(joints, colour):
            for a, b in BONES:
                if joints.get(a) is not None and joints.get(b) is not None:
                    dr.line([px(joints[a]), px(joints[b])], fill=colour, width=2)
            for p in joints.values():
                if p is not None:
                    x, y = px(p)
                    dr.ellipse([x - 2, y - 2, x + 2, y + 2], fill=colour)

        skeleton(e['joints'], (40, 200, 60))
        people = poses[i]['people']
        if people:
            hip = np.mean([e['joints']['hip_left'], e['joints']['hip_right']], 0)

            def dist(p):
                q = [j['position'] for j in p['joints'] if j['position'] is not None]
                return np.linalg.norm(np.mean(q, 0) - hip) if q else np.inf

            best = min(people, key=dist)
            skeleton({j['name']: j['position'] for j in best['joints']}, (230, 40, 40))
        dr.text((4, 4), f'{e["png"]} action {e["action"]}', fill=(255, 255, 0))
        tiles.append(im)
    cols = 7
    w, h = tiles[0].size
    sheet = Image.new('RGB', (w * cols, h * ((len(tiles) + cols - 1) // cols)))
    for n, t in enumerate(tiles):
        sheet.paste(t, ((n % cols) * w, (n // cols) * h))
    sheet.save(f'{out}/sheet.png')
    print(f'-> {out}/sheet.png')


if __name__ == '__main__':
    main()
