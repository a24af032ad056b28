#!/usr/bin/env bash
# A run whose disk fills up: on a 3 MB tmpfs, raycast-gen must stop with a clear error (exit 1),
# leave a file that says it is incomplete and whose committed samples all verify, and finish it
# with --resume once there is space again, equal to an uninterrupted run (h5diff).
# Needs root (it mounts a tmpfs). Usage: tools/disk-full-ci.sh RAYCAST_GEN_BINARY
set -euo pipefail
gen=$(realpath "${1:?usage: tools/disk-full-ci.sh RAYCAST_GEN_BINARY}")
command -v h5diff >/dev/null || { apt-get update -q && apt-get install -y -q hdf5-tools >/dev/null; }
work=$(mktemp -d)
mkdir "$work/small"
mount -t tmpfs -o size=3m tmpfs "$work/small"
trap 'umount "$work/small" 2>/dev/null || true; rm -rf "$work"' EXIT
run=(--set 2 --n 300 --seed 3 --width 160 --height 120)
"$gen" "${run[@]}" --out "$work/whole.h5" >/dev/null 2>&1
rc=0
"$gen" "${run[@]}" --out "$work/small/s.h5" >"$work/full.log" 2>&1 || rc=$?
if [ "$rc" != 1 ] || ! grep -q "disk is full" "$work/full.log"; then
  echo "disk full: expected exit 1 and a 'disk is full' error, got $rc:"; cat "$work/full.log"; exit 1
fi
echo "disk full: $(grep '^error' "$work/full.log")"
report=$("$gen" verify "$work/small/s.h5")
case "$report" in
  *"ok, incomplete"*) echo "disk full: $report" ;;
  *) echo "disk full: the file left behind is not a sound incomplete file: $report"; exit 1 ;;
esac
mount -o remount,size=64m "$work/small"
"$gen" "${run[@]}" --out "$work/small/s.h5" --resume 2>&1 | tail -1
h5diff -c "$work/whole.h5" "$work/small/s.h5" >/dev/null ||
  { echo "disk full: the resumed file differs from an uninterrupted run"; exit 1; }
echo "disk full: --resume with space again gives the same file as an uninterrupted run"
