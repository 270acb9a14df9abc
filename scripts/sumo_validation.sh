#!/usr/bin/env bash
# Every controller in both worlds (docs/sumo.md): the abstract corridor and SUMO,
# on the small ring and on beijing-line-16, side by side; then the table and a figure.
# Usage: scripts/sumo_validation.sh [OUT] [DEBUNCH]   (default out/sumo-validation, build/debunch)
#   SEEDS (default 10) seeds per controller in each world; SCENARIOS to choose;
#   MODEL=FILE a drl model (default: trained here, M5, 2000 episodes, about 15 s); drl-robust
#   is the model shipped in the binary.
# beijing-line-16: 25-30 CPU-s per SUMO run, 8 controllers x SEEDS runs plus its calibration;
# with SEEDS=10 it took 55 minutes on 2 cores (partly shared), longer on a loaded machine.
set -euo pipefail
out=${1:-out/sumo-validation}
exe=${2:-build/debunch}
seeds=${SEEDS:-10}
here=$(cd "$(dirname "$0")/.." && pwd)
scenarios=${SCENARIOS:-"$here/scenarios/examples/sumo-small-ring.toml beijing-line-16"}
mkdir -p "$out"
model=${MODEL:-}
if [ -z "$model" ]; then
  model="$out/model/model.json"
  [ -f "$model" ] || "$exe" train --downstream 5 --out "$out/model" -q > /dev/null
fi
ctl=none,schedule,headway,backward,two-way,mpc,drl,drl-robust
for sc in $scenarios; do
  name=$(basename "$sc" .toml)
  "$exe" evaluate --scenario "$sc" -c "$ctl" --model "$model" -S "$seeds" --out "$out/$name/abstract" > /dev/null
  "$exe" evaluate --backend sumo --scenario "$sc" -c "$ctl" --model "$model" -S "$seeds" --threads 2 \
    --out "$out/$name/sumo" > /dev/null
  for c in headway mpc; do
    "$exe" simulate --scenario "$sc" -c "$c" --seed 0 --out "$out/$name/abstract-$c" > /dev/null
  done
  /usr/bin/python3 "$here/figures/sumo_compare.py" "$out/$name/abstract-mpc/visits.csv" \
    "$out/$name/sumo/runs/mpc/seed-0/visits.csv" "$out/$name/time_space_mpc.png" --title "$name, mpc, seed 0"
done
/usr/bin/python3 - "$out" $scenarios <<'PY'
import csv, os, sys
out = sys.argv[1]
measures = ["rms_schedule_deviation", "rms_headway_deviation", "headway_cv", "excess_wait_time", "bunching_share",
            "total_cost"]
lines = []
for sc in sys.argv[2:]:
    name = os.path.basename(sc)[:-5] if sc.endswith(".toml") else sc
    rows = {}
    for world in ("abstract", "sumo"):
        with open(os.path.join(out, name, world, "evaluation.csv")) as f:
            for r in csv.DictReader(f):
                rows[(world, r["controller"], r["measure"])] = float(r["mean"])
    cross = {}
    with open(os.path.join(out, name, "sumo", "sumo_seeds.csv")) as f:
        for r in csv.DictReader(f):
            cross.setdefault(r["controller"], []).append(float(r["mean_cross_street_delay"]))
    ctls = sorted({k[1] for k in rows}, key=lambda c: ["none", "schedule", "headway", "backward", "two-way", "mpc",
                                                      "drl", "drl-robust"].index(c))
    lines.append(f"\n### {name}: abstract / SUMO (mean over seeds)\n")
    lines.append("| controller | " + " | ".join(m.replace("_", " ") for m in measures) + " | cross-street delay (s/car) |")
    lines.append("|---" * (len(measures) + 2) + "|")
    for c in ctls:
        cells = [f"{rows[('abstract', c, m)]:.3g} / {rows[('sumo', c, m)]:.3g}" for m in measures]
        cd = cross.get(c, [])
        lines.append(f"| {c} | " + " | ".join(cells) + f" | {sum(cd) / max(1, len(cd)):.2f} |")
    for world in ("abstract", "sumo"):
        rank = sorted(ctls, key=lambda c: rows[(world, c, "total_cost")])
        lines.append(f"\n{world} ranking by total cost: " + " < ".join(rank))
text = "\n".join(lines) + "\n"
open(os.path.join(out, "validation.md"), "w").write(text)
print(text)
PY
