#!/bin/bash
# Usage: scripts/heldout_lines.sh build/debunch OUT_DIR [SEEDS]: writes OUT_DIR/heldout.csv
# (line,controller,total_cost,rms_e_over_floor,rms_d_over_floor), one evaluate per line.
# drl-robust vs mpc vs the classic controllers on held-out generated lines (seeds 10001..10020).
bin=$1; out=$2; seeds=${3:-20}
mkdir -p $out
echo "line,controller,total_cost,rms_e_over_floor,rms_d_over_floor" > $out/heldout.csv
for s in $(seq 10001 10020); do
  $bin scenario random --seed $s --out $out/random-$s.toml 2>/dev/null
  $bin evaluate --scenario $out/random-$s.toml -c none,schedule,headway,backward,two-way,mpc,drl-robust --seeds $seeds --out $out/ev-$s > $out/ev-$s.txt
  /usr/bin/python3 - $out/ev-$s/evaluation.csv $s $out/ev-$s.txt >> $out/heldout.csv <<'PY'
import csv, sys, re
rows = list(csv.DictReader(open(sys.argv[1])))
txt = open(sys.argv[3]).read()
floor = float(re.search(r"Noise floor \(RMS std of the delay on a move\): ([0-9.]+)", txt).group(1))
by = {}
for r in rows:
    by.setdefault(r["controller"], {})[r["measure"]] = float(r["mean"])
for c, m in by.items():
    print(f"random-{sys.argv[2]},{c},{m['total_cost']:.6g},{m['rms_schedule_deviation']/floor:.4g},{m['rms_headway_deviation']/floor:.4g}")
PY
done
