#!/usr/bin/env bash
# Installs the build tree into a temporary prefix, builds tests/consumer/ (a project of its
# own) against it through find_package(debunch CONFIG REQUIRED) and debunch::core, runs it,
# and checks its measures against the installed `debunch simulate` of the same run.
#   tests/consumer/run.sh [BUILD_DIR]     (default: build; built already)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
build="$(cd "${1:-$root/build}" && pwd)"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
prefix="$tmp/prefix"

cmake --install "$build" --prefix "$prefix" > "$tmp/install.log" 2>&1 || { cat "$tmp/install.log"; exit 1; }
expected=(bin/debunch lib/libdebunch_core.a include/debunch/sim/simulation.hpp
          lib/cmake/debunch/debunch-config.cmake share/debunch/figures/plot.py)
if [ -e "$build/man/pages.stamp" ]; then
  expected+=(share/man/man1/debunch.1 share/man/man1/debunch-simulate.1)
else
  echo "consumer: this build has no man pages (help2man was not found when it was configured)"
fi
for f in "${expected[@]}"; do
  [ -e "$prefix/$f" ] || { echo "consumer: $f not installed"; exit 1; }
done

# Configured with the prefix only: no path into the source or build tree.
cmake -S "$here" -B "$tmp/consumer" -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH="$prefix" \
  > "$tmp/configure.log" 2>&1 || { cat "$tmp/configure.log"; exit 1; }
grep -q "debunch .* from $prefix/lib/cmake/debunch" "$tmp/configure.log" \
  || { echo "consumer: debunch was not found in $prefix:"; cat "$tmp/configure.log"; exit 1; }
cmake --build "$tmp/consumer" -j"$(nproc)" > "$tmp/build.log" 2>&1 || { cat "$tmp/build.log"; exit 1; }

# Run from an empty directory, as a user of the installation would.
mkdir "$tmp/run" && cd "$tmp/run"
"$tmp/consumer/consumer" 3 > consumer.txt
cat consumer.txt
"$prefix/bin/debunch" simulate --scenario beijing-line-16 --controller none --seed 3 --out cli > /dev/null
/usr/bin/python3 - consumer.txt cli/summary.json <<'PY'
import json, math, sys
lines = open(sys.argv[1]).read().split("\n")
assert lines[0] == "scenario beijing-line-16 controller none seed 3", lines[0]
ours = {k: float(v) for k, v in (l.split() for l in lines[1:] if l)}
summary = json.load(open(sys.argv[2]))
def find(d):  # the measures object of summary.json, wherever it sits
    if isinstance(d, dict):
        if "total_cost" in d and not isinstance(d["total_cost"], (dict, list)):
            return d
        for v in d.values():
            r = find(v)
            if r: return r
    return None
theirs = find(summary)
assert theirs, "no measures in summary.json"
assert len(ours) >= 14, ours
for k, v in ours.items():
    w = float(theirs[k])
    assert math.isclose(v, w, rel_tol=1e-9, abs_tol=1e-9), (k, v, w)
print(f"consumer: {len(ours)} measures equal to debunch simulate's (total_cost {ours['total_cost']:.3f})")
PY
version="$("$prefix/bin/debunch" --version)"
echo "$version"
[[ "$version" =~ ^debunch\ [0-9]+\.[0-9]+\.[0-9]+\ \(commit\ ([0-9a-f]{4,}|unknown)\)$ ]] \
  || { echo "consumer: unexpected --version: $version"; exit 1; }
echo "consumer: OK"
