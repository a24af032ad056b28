#!/usr/bin/env python3
"""A contact sheet of label overlays (`fcn predict` writes <stem>.overlay.png: parts in the
Table 3.1 colours over the depth in grey), one row a frame, one column a model, each picture
captioned, for looking at models side by side as a person would.

usage: contact-sheet.py OUT.png --columns NAME... --row LABEL OVERLAY... [--row ...] [--width W]
Frames whose licence does not allow it must not be written into the repository: put such
sheets under out/ (git ignores it)."""
import argparse

from PIL import Image, ImageDraw

ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
ap.add_argument('out')
ap.add_argument('--columns', nargs='+', required=True)
ap.add_argument('--row', nargs='+', action='append', required=True, metavar='LABEL OVERLAY')
ap.add_argument('--width', type=int, default=320, help='width of each picture (pixels)')
a = ap.parse_args()
for r in a.row:
    if len(r) != len(a.columns) + 1:
        ap.error(f'row {r[0]}: {len(r) - 1} pictures for {len(a.columns)} columns')
w = a.width
h = w * 3 // 4
cap = 18
sheet = Image.new('RGB', (w * len(a.columns), cap + (h + cap) * len(a.row)), 'white')
d = ImageDraw.Draw(sheet)
for j, c in enumerate(a.columns):
    d.text((j * w + 4, 3), c, fill='black')
for i, (label, *pics) in enumerate(a.row):
    y = cap + i * (h + cap)
    d.text((4, y + 3), label, fill='black')
    for j, p in enumerate(pics):
        sheet.paste(Image.open(p).convert('RGB').resize((w, h)), (j * w, y + cap))
sheet.save(a.out)
