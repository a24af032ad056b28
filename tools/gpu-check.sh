#!/usr/bin/env bash
# The CUDA proof in one call, on a machine with an NVIDIA card and no network:
#   1. builds fcn and the device_check example with --features cuda (offline when a vendored
#      tree is there: `cargo vendor vendor-crates` beside .cargo/config.toml, as cargo vendor
#      prints, carried along);
#   2. compares the shipped model's class scores on two fixed generated frames with the CPU's,
#      stored in tools/gpu-check/reference.safetensors: max |Δ| ≤ 1e-3, labels ≥ 99.9 % equal
#      (crates/fcn/examples/device_check.rs; exit 1 otherwise);
#   3. trains and predicts there: `fcn bench --quick` (training images/s of both networks,
#      inference ms/frame) and `fcn predict --input` on the real frame five_people.pcd.
# What the machine needs: the CUDA toolkit (nvcc, for candle's kernels), the NVIDIA driver,
# libhdf5-dev and pkg-config, a Rust toolchain; nothing from the network when vendored.
#   tools/gpu-check.sh [--device cuda|cpu] [--no-bench]
# CI runs `tools/gpu-check.sh --device cpu --no-bench`: the same comparison against the same
# references on the CPU, so a change to the network's numbers (or a new shipped model whose
# reference was not written again) fails it. After shipping a model, write the reference anew:
#   cargo run --release -p fcn --example device_check -- --write tools/gpu-check/reference.safetensors
set -euo pipefail
device=cuda bench=1
while [ $# -gt 0 ]; do
  case $1 in
    --device) device=${2:?--device takes cuda or cpu}; shift 2 ;;
    --no-bench) bench=0; shift ;;
    *) echo "usage: tools/gpu-check.sh [--device cuda|cpu] [--no-bench]" >&2; exit 2 ;;
  esac
done
cd "$(dirname "$0")/.."
features=(); [ "$device" = cuda ] && features=(--features cuda)
offline=(); [ -d vendor-crates ] && offline=(--offline)
if [ "$device" = cuda ]; then
  command -v nvcc > /dev/null || { echo "error: nvcc not found: the CUDA build needs the CUDA toolkit" >&2; exit 2; }
  nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader || true
fi
cargo build --release -q "${offline[@]}" -p fcn --example device_check "${features[@]}"
cargo build --release -q "${offline[@]}" --bin fcn "${features[@]}"
target/release/examples/device_check --device "$device" tools/gpu-check/reference.safetensors
[ "$bench" = 1 ] || exit 0
target/release/fcn bench --quick --runs 3 --device "$device"
real=${REAL:-../shared/real}
if [ -e "$real/five_people.pcd" ]; then
  out=$(mktemp -d)
  target/release/fcn predict --input "$real/five_people.pcd" --out "$out" --device "$device"
  rm -rf "$out"
fi
