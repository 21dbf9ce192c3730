#!/usr/bin/env bash
# On a machine with a real GPU: build, list adapters, run the GPU parity tests on that GPU, and
# benchmark it against the CPU reference in the same run. Writes gpu-check.log (and, when $OUT is
# set, copies it there).
#
#   scripts/gpu-check.sh [REALISATIONS]     (default 10000)
#
# wgpu needs the vendor's Vulkan driver: on a headless NVIDIA server the ICD file
# (nvidia_icd.json, usually /usr/share/vulkan/icd.d or /etc/vulkan/icd.d). Without it wgpu sees
# only llvmpipe, and this script says so and stops.
set -uo pipefail
cd "$(dirname "$0")/.."
R=${1:-10000}
LOG=gpu-check.log
: > "$LOG"
say() { echo "$@" | tee -a "$LOG"; }

say "== $(date -u) on $(hostname)"
command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv | tee -a "$LOG"
ls /usr/share/vulkan/icd.d /etc/vulkan/icd.d 2>/dev/null | tee -a "$LOG"
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}
cargo build --release 2>&1 | tail -2 | tee -a "$LOG"
./target/release/dpmc info | tee -a "$LOG"
if ! ./target/release/dpmc info | grep -q "used by --backend gpu"; then
  say "NO HARDWARE GPU VISIBLE TO WGPU: install/expose the NVIDIA Vulkan ICD; not benchmarking."
  [ -n "${OUT:-}" ] && cp "$LOG" "$OUT/"
  exit 2
fi
NAME=$(./target/release/dpmc info | grep -B2 "used by --backend gpu" | head -1 | cut -d'[' -f1 | xargs)
say "== parity tests on $NAME"
DPMC_CI=1 DPMC_ADAPTER="$NAME" cargo test --release --test gpu 2>&1 | grep -E "^test |test result|GPU tests on|panicked" | tee -a "$LOG"
say "== bench ($R realisations, 3 h full scale, the sea on the record grid, DP)"
./target/release/dpmc bench --backend gpu --adapter "$NAME" --realisations "$R" 2>&1 | tee -a "$LOG"
[ -n "${OUT:-}" ] && cp "$LOG" "$OUT/"
exit 0
