#!/usr/bin/env bash
# The SUMO backend's speed (docs/sumo.md): wall seconds per simulated hour and bus
# visits per second of `debunch sumo` on the tiny test ring and on beijing-line-16, and the
# speed-up of seeds run as parallel processes (`evaluate --backend sumo --threads 1` vs 2).
# Usage: bench/sumo_bench.sh [DEBUNCH]   (default build/debunch; SEEDS=4 for the speed-up;
#   SCENARIOS="tiny beijing-line-16" to choose, PARALLEL=tiny|beijing-line-16 for the speed-up)
# The network and its calibration are prepared first and not timed.
set -euo pipefail
exe=${1:-build/debunch}
seeds=${SEEDS:-4}
out=$(mktemp -d "${TMPDIR:-/tmp}/debunch-sumo-bench-XXXXXX")
trap 'rm -rf "$out"' EXIT
here=$(cd "$(dirname "$0")/.." && pwd)
tiny="$here/scenarios/examples/sumo-tiny-ring.toml"
echo "load before: $(cut -d' ' -f1-3 /proc/loadavg)"
printf "%-18s %-9s %9s %12s %14s %12s\n" scenario controller wall_s simulated_h wall_s_per_h visits_per_s
pick() { [ "$1" = tiny ] && echo "$tiny" || echo "$1"; }
for s in ${SCENARIOS:-tiny beijing-line-16}; do
  sc=$(pick "$s")
  name=$(basename "$sc" .toml)
  "$exe" sumo --scenario "$sc" --controller none --seed 0 --out "$out/$name/prep" --net "$out/$name/net" > /dev/null
  for ctl in none headway mpc; do
    start=$(date +%s.%N)
    "$exe" sumo --scenario "$sc" --controller "$ctl" --seed 1 --out "$out/$name/$ctl" --net "$out/$name/net" > /dev/null
    wall=$(echo "$(date +%s.%N) - $start" | bc -l)
    sim=$(/usr/bin/python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['simulated_seconds'])" "$out/$name/$ctl/summary.json")
    visits=$(($(wc -l < "$out/$name/$ctl/visits.csv") - 1))
    printf "%-18s %-9s %9.2f %12.3f %14.2f %12.0f\n" "$name" "$ctl" "$wall" "$(echo "$sim / 3600" | bc -l)" \
      "$(echo "$wall * 3600 / $sim" | bc -l)" "$(echo "$visits / $wall" | bc -l)"
  done
done
echo
par=$(pick "${PARALLEL:-beijing-line-16}")
pname=$(basename "$par" .toml)
echo "parallel processes: evaluate --backend sumo on $pname, none,headway x $seeds seeds"
printf "%8s %9s %9s\n" processes wall_s speedup
base=""
for t in 1 2; do
  start=$(date +%s.%N)
  "$exe" evaluate --backend sumo --scenario "$par" -c none,headway -S "$seeds" --threads "$t" \
    --out "$out/eval$t" --net "$out/$pname/net" > /dev/null
  wall=$(echo "$(date +%s.%N) - $start" | bc -l)
  [ -z "$base" ] && base=$wall
  printf "%8d %9.2f %9.2f\n" "$t" "$wall" "$(echo "$base / $wall" | bc -l)"
done
cmp -s "$out/eval1/evaluation_seeds.csv" "$out/eval2/evaluation_seeds.csv" || { echo "evaluation differs between 1 and 2 processes" >&2; exit 1; }
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)"
