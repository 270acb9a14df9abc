#!/usr/bin/env bash
# Sets up, builds and runs debunch. Without arguments: the main job, `debunch reproduce`
# on the built-in scenarios (the paper's Section 4 over 100 seeds: out/reproduce/report.md).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
if [ $# -eq 0 ]; then
  set -- reproduce --out out/reproduce
fi
exec build/debunch "$@"
