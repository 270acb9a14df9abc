#!/usr/bin/env bash
# Wall time of one sweep on 1, 2, ... MPI ranks, one thread each (docs/scaling.md).
# Usage: bench/sweep_scaling.sh [DEBUNCH] [RANKS ...]     (default: build/debunch 1 2)
# Prints per run: ranks, wall seconds, speed-up over 1 rank, and the time of one unit (a
# point's seed under every controller) = wall x ranks / units; checks that every run wrote
# the same sweep.csv as the first.
set -euo pipefail
exe=${1:-build/debunch}
shift || true
ranks=("$@")
[ ${#ranks[@]} -eq 0 ] && ranks=(1 2)
out=$(mktemp -d "${TMPDIR:-/tmp}/debunch-scaling-XXXXXX")
trap 'rm -rf "$out"' EXIT
seeds=${SEEDS:-800}
# 6 x 2 points x 800 seeds = 9600 units of 5 controllers on the 19-bus Table 2 line.
args=(sweep --scenario beijing-line-16 -c none,schedule,headway,two-way,mpc -S "$seeds" --threads 1 --no-figures
      --set disturbance.delay.std=5:30:5 --set stations.signals=0,2)
units=$((6 * 2 * seeds))
mpi=(mpirun --oversubscribe)
[ "$(id -u)" -eq 0 ] && mpi+=(--allow-run-as-root)
echo "load before: $(cut -d' ' -f1-3 /proc/loadavg)"
printf "%6s %10s %9s %14s\n" ranks wall_s speedup unit_ms
base=""
for k in "${ranks[@]}"; do
  start=$(date +%s.%N)
  if [ "$k" -eq 1 ]; then "$exe" "${args[@]}" --out "$out/r$k" >/dev/null 2>&1
  else "${mpi[@]}" -np "$k" "$exe" "${args[@]}" --out "$out/r$k" >/dev/null 2>&1; fi
  wall=$(echo "$(date +%s.%N) - $start" | bc -l)
  [ -z "$base" ] && base=$wall
  cmp -s "$out/r${ranks[0]}/sweep.csv" "$out/r$k/sweep.csv" || { echo "ranks $k: sweep.csv differs" >&2; exit 1; }
  printf "%6d %10.2f %9.2f %14.3f\n" "$k" "$wall" "$(echo "$base / $wall" | bc -l)" \
    "$(echo "$wall * $k * 1000 / $units" | bc -l)"
done
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)"
