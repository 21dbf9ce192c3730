#!/usr/bin/env bash
# The observer table of docs/physics.md section 6: DP position SD (full scale, no wind) per wave
# heading on the default campaign with the shipped Kalman filter and with the ideal observer
# (`[dp] observer = "ideal"`), 20 seeds, beside the measured (Tables 16/20).
#   scripts/observer-table.sh [DPMC]     (DPMC: the binary, default target/release/dpmc)
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
dpmc="${1:-$repo/target/release/dpmc}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
sed "s#^vessel = \"../#vessel = \"$repo/#" "$repo/campaigns/drillship-1to40.toml" > "$work/kalman.toml"
sed 's#^\[dp\]#[dp]\nobserver = "ideal"#' "$work/kalman.toml" > "$work/ideal.toml"
for obs in kalman ideal; do
  "$dpmc" run "$work/$obs.toml" --seeds 20 --out "$work/$obs" --backend cpu > /dev/null 2>&1
done
python3 - "$work" "$repo/data/drillship-1to40/stationkeeping.csv" <<'PY'
import csv, sys
work, measured = sys.argv[1], sys.argv[2]
def sd(obs):
    rows = csv.DictReader(open(f"{work}/{obs}/summary.csv"))
    return {float(r["wave_heading_deg"]): float(r["sd_position_fs_m"]) for r in rows
            if r["method"] == "dp" and r["environment"] == "none"}
m = {r["wave_heading"]: float(r["value"]) for r in csv.DictReader(open(measured))
     if r["method"] == "dp" and r["wind"] == "none" and r["quantity"] == "sd_position"}
k, i = sd("kalman"), sd("ideal")
print("| controller input | head (m) | quartering (m) | beam (m) |")
print("|---|---|---|---|")
print("| Kalman filter, wave-filtering rule (the default) | " + " | ".join(f"{k[h]:.2f}" for h in (0.0, 45.0, 90.0)) + " |")
print("| ideal observer (PD on the true LF state) | " + " | ".join(f"{i[h]:.2f}" for h in (0.0, 45.0, 90.0)) + " |")
print("| measured (Tables 16/20) | " + " | ".join(f"{m[h]:.1f}" for h in ("head", "quartering", "beam")) + " |")
print("| default / measured | " + " | ".join(f"{k[h] / m[n]:.2f}" for h, n in ((0.0, "head"), (45.0, "quartering"), (90.0, "beam"))) + " |")
print("| default / ideal | " + " | ".join(f"{k[h] / i[h]:.2f}" for h in (0.0, 45.0, 90.0)) + " |")
PY
