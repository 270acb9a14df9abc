#!/usr/bin/env bash
# Robustness: controllers under conditions they were not tuned
# for, each a `debunch sweep` of one key around the line's nominal value, then
# figures/robustness.py draws total cost against the shift (OUT/robustness.png).
# Usage: scripts/robustness.sh [OUT] [-- extra sweep flags, e.g. --model drl=out/M5/model.json]
#   env: DEBUNCH (default build/debunch), LINES (default "beijing-line-16
#   beijing-line-16-high-volume"), CONTROLLERS, SEEDS (100).
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/robustness}
shift || true
[ "${1:-}" = "--" ] && shift
exe=${DEBUNCH:-build/debunch}
lines=${LINES:-beijing-line-16 beijing-line-16-high-volume}
controllers=${CONTROLLERS:-none,schedule,headway,backward,two-way,mpc,drl}
seeds=${SEEDS:-100}
sweep() {  # line, folder, --set arguments...
  local line=$1 folder=$2
  shift 2
  "$exe" sweep --scenario "$line" -c "$controllers" -S "$seeds" --no-figures "$@" "${extra[@]}" \
    --out "$out/$line/$folder" >/dev/null
}
extra=("$@")
start=$(date +%s)
for line in $lines; do
  sweep "$line" delay_std --set disturbance.delay.std=5:20:2.5
  sweep "$line" volume_shift --set disturbance.delay.volume_shift=0:20:5
  # min and max move together (a grid would pair every min with every max): one sweep each.
  for w in 0 0.01 0.02 0.03 0.04 0.05; do
    sweep "$line" "demand_noise/$w" --set "disturbance.demand.min=-$w" --set "disturbance.demand.max=$w"
  done
  # One bus more keeps H = 300 s (more layover); 18 buses cannot cover the cycle of
  # Table 2 at 300 s (scenarios/README.md), so one fewer runs at the least whole-second
  # headway they can keep, 316 s (the cycle grows with H: 5209 s + 1.5 H).
  sweep "$line" buses/19-20 --set service.buses=19,20
  sweep "$line" buses/18 --set service.buses=18 --set service.headway=316
  echo "robustness: $line done ($(( $(date +%s) - start )) s)"
done
/usr/bin/python3 figures/robustness.py "$out"
echo "robustness: $(( $(date +%s) - start )) s wall"
