#!/bin/sh
# Run a campaign on the CPU and check it against a committed baseline and an absolute watch
# circle. Usage: check-watch-circle.sh CAMPAIGN BASELINE_DIR MAX_P90_RADIUS [SEEDS]
set -eu
campaign=$1
baseline=$2
max_p90=$3
seeds=${4:-40}
out=results/ci/$(basename "$campaign" .toml)
dpmc run "$campaign" --seeds "$seeds" --backend cpu --out "$out" --fresh
dpmc compare "$baseline" "$out" \
    --stat radius_max_p90_m=0.10 --stat sd_position_m=0.10 \
    --stat mean_fx_n --stat mean_fy_n --stat mean_mz_nm \
    --max "radius_max_p90_m=$max_p90" --out "$out/compare.md"
