#!/usr/bin/env bash
# The readers' fuzzing campaign (docs/fuzzing.md): builds the cargo-fuzz targets of fuzz/,
# builds their seed corpora from the real files of ../shared/real and generated ones (into
# fuzz/corpus/, never committed), runs every target for RUNS executions (HDF5_RUNS for the
# target that goes through libhdf5) and prints per target: executions, crashes, seconds.
#
#   tools/fuzz.sh [TARGET...]        RUNS=1000000 HDF5_RUNS=100000 by default
#
# Needs cargo-fuzz (`cargo install cargo-fuzz`); on stable Rust RUSTC_BOOTSTRAP=1 lets it pass
# its -Z flags. One job, one worker (-jobs=1 -workers=1), 2 GiB RSS, 10 s a case.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
REAL=${REAL:-$ROOT/../shared/real}
RUNS=${RUNS:-1000000}
HDF5_RUNS=${HDF5_RUNS:-100000}
ALL=(pcd_ascii pcd_binary pcd_compressed lzf png hdf5 gltf scene_toml config_json)
TARGETS=("${@:-${ALL[@]}}")
export RUSTC_BOOTSTRAP=1
# No sanitizer (the readers are safe Rust; libhdf5 is not instrumented), debug assertions and
# overflow checks on: an integer overflow is a finding.
FLAGS=(-s none -a)

max_len() {
  case $1 in
    lzf) echo 4096 ;;
    pcd_*) echo 8192 ;;
    png) echo 4096 ;;
    hdf5) echo 32768 ;;
    gltf) echo 8192 ;;
    scene_toml | config_json) echo 8192 ;;
  esac
}

(cd fuzz && cargo fuzz build "${FLAGS[@]}")
BIN=$ROOT/fuzz/target/x86_64-unknown-linux-gnu/release
rm -rf fuzz/corpus/seeds
SEEDS_OUT=fuzz/corpus/seeds SEEDS_REAL="$REAL" SEEDS_REPO="$ROOT" "$BIN/seeds"
# The real files as they are too (libFuzzer cuts a seed to -max_len).
cp "$REAL/five_people.pcd" fuzz/corpus/seeds/pcd_compressed/five_people.pcd
cp "$REAL"/rooms-dev/png16/0000.png fuzz/corpus/seeds/png/rooms-0000.png
if [[ -x target/release/raycast-gen ]]; then
  target/release/raycast-gen --set room --print-config > fuzz/corpus/seeds/scene_toml/print-config-room.toml || true
fi

printf '%-16s %12s %8s %8s\n' target executions crashes seconds
for t in "${TARGETS[@]}"; do
  runs=$RUNS
  [[ $t == hdf5 ]] && runs=$HDF5_RUNS
  mkdir -p "fuzz/corpus/$t" "fuzz/artifacts/$t"
  log=fuzz/artifacts/$t/run.log
  start=$(date +%s)
  set +e
  (cd fuzz && "$BIN/$t" "corpus/$t" "corpus/seeds/$t" -runs="$runs" -max_len="$(max_len "$t")" \
    -rss_limit_mb=2048 -timeout=10 -jobs=1 -workers=1 -print_final_stats=1 \
    -artifact_prefix="artifacts/$t/") > "$log" 2>&1
  rc=$?
  set -e
  secs=$(($(date +%s) - start))
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
  crashes=$(find "fuzz/artifacts/$t" -name 'crash-*' -o -name 'timeout-*' -o -name 'oom-*' | wc -l)
  printf '%-16s %12s %8s %8s%s\n' "$t" "${execs:-?}" "$crashes" "$secs" "$([[ $rc == 0 ]] || echo "  (exit $rc, see $log)")"
done
