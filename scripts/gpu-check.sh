#!/usr/bin/env bash
# The GPU check, one script that finishes within about 8 minutes on one GPU: build, list the
# adapters, run the GPU parity tests on the chosen GPU, `dpmc bench` at 1e3, 1e4 and 1e5
# realisations (3-hour full-scale records; the timing split into the signals pass and the time
# loop), and the drillship campaign with 100 seeds on the GPU; writes gpu-check.md (the report)
# and gpu-check.log, copied to $OUT when it is set.
#
#   scripts/gpu-check.sh                 on a machine with a hardware GPU
#   scripts/gpu-check.sh --reduced       any adapter, llvmpipe included (CI): 2/4/8
#                                        realisations, 1 seed of the campaign; no cargo steps
#                                        (build, parity tests) when DPMC_BIN names a binary
#
# wgpu needs the vendor's Vulkan driver: on a headless NVIDIA server the ICD file
# (nvidia_icd.json, usually /usr/share/vulkan/icd.d or /etc/vulkan/icd.d). Without it wgpu sees
# only llvmpipe; the full check says so and stops (exit 2).
set -uo pipefail
cd "$(dirname "$0")/.."
REDUCED=0
[ "${1:-}" = "--reduced" ] && REDUCED=1
LOG=gpu-check.log
REPORT=gpu-check.md
: > "$LOG"
say() { echo "$@" | tee -a "$LOG"; }
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}
finish() {
  [ -n "${OUT:-}" ] && cp "$LOG" "$REPORT" "$OUT/" 2>/dev/null
  exit "$1"
}

say "== $(date -u) on $(hostname)"
command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv | tee -a "$LOG"
ls /usr/share/vulkan/icd.d /etc/vulkan/icd.d 2>/dev/null | tee -a "$LOG"
BIN=${DPMC_BIN:-}
if [ -z "$BIN" ]; then
  cargo build --release 2>&1 | tail -2 | tee -a "$LOG"
  BIN=./target/release/dpmc
fi
"$BIN" info | tee -a "$LOG"
if "$BIN" info | grep -q "used by --backend gpu"; then
  NAME=$("$BIN" info | grep -B2 "used by --backend gpu" | head -1 | cut -d'[' -f1 | xargs)
elif [ "$REDUCED" = 1 ]; then
  NAME=llvmpipe
else
  say "NO HARDWARE GPU VISIBLE TO WGPU: install/expose the NVIDIA Vulkan ICD; not benchmarking."
  : > "$REPORT"
  finish 2
fi
if [ "$REDUCED" = 1 ]; then SIZES="2 4 8"; SEEDS=1; REPEATS=1; else SIZES="1000 10000 100000"; SEEDS=100; REPEATS=2; fi
{
  echo "# GPU check: $NAME"
  echo
  echo "$(date -u), $(hostname), \`scripts/gpu-check.sh$([ "$REDUCED" = 1 ] && echo " --reduced")\`"
  echo
} > "$REPORT"

if [ -z "${DPMC_BIN:-}" ]; then
  say "== parity tests on $NAME"
  DPMC_CI=1 DPMC_ADAPTER="$NAME" cargo test --release --test gpu --test backend_suite 2>&1 \
    | grep -E "^test |test result|GPU tests on|panicked" | tee -a "$LOG" | tee /tmp/gpu-check-parity.txt
  { echo "## Parity (tests/gpu.rs, tests/backend_suite.rs)"; echo; echo '```'; grep "test result" /tmp/gpu-check-parity.txt; echo '```'; echo; } >> "$REPORT"
fi

say "== bench on $NAME: sizes $SIZES (3 h full scale, DP, beam sea and wind), the CPU (lanes engine) in the same run"
{ echo "## dpmc bench"; echo; echo '```'; } >> "$REPORT"
FIRST=1
for R in $SIZES; do
  BASE=--no-baseline
  [ "$FIRST" = 1 ] && BASE=
  FIRST=0
  "$BIN" bench --backend gpu --adapter "$NAME" --realisations "$R" --repeats "$REPEATS" $BASE 2>&1 | tee -a "$LOG" \
    | grep "^bench\|^baseline" >> "$REPORT"
done
# Both FFTs of the signals pass at the middle size, same run (the lines above use the adapter's
# default: four-step on a GPU, Stockham on a software adapter).
MID=$(echo $SIZES | cut -d' ' -f2)
for FFT in four-step stockham; do
  "$BIN" bench --backend gpu --adapter "$NAME" --realisations "$MID" --repeats "$REPEATS" --no-baseline --gpu-fft "$FFT" 2>&1 \
    | tee -a "$LOG" | grep "^bench" >> "$REPORT"
done
echo '```' >> "$REPORT"

say "== the drillship campaign, $SEEDS seeds on $NAME"
RUN_DIR=$(mktemp -d)
START=$(date +%s.%N)
"$BIN" run campaigns/drillship-1to40.toml --seeds "$SEEDS" --backend gpu --adapter "$NAME" --out "$RUN_DIR" --fresh 2>&1 \
  | tail -1 | tee -a "$LOG" > /tmp/gpu-check-run.txt
STATUS=${PIPESTATUS[0]}
END=$(date +%s.%N)
{
  echo
  echo "## campaigns/drillship-1to40.toml, $SEEDS seeds"
  echo
  echo "$(cat /tmp/gpu-check-run.txt) (wall $(awk "BEGIN{printf \"%.1f\", $END - $START}") s including start-up)"
} >> "$REPORT"
rm -rf "$RUN_DIR"
cat "$REPORT" >> "$LOG"
[ "$STATUS" = 0 ] || finish 1
finish 0
