#!/usr/bin/env bash
# Sets up, builds and runs debunch. Without arguments: the main job on the built-in
# default scenario (beijing-line-16), 100 seeds, every classic controller on the same draws.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
if [ $# -eq 0 ]; then
  set -- evaluate --scenario beijing-line-16 --controllers none,schedule,headway --seeds 100 --out out/evaluate
fi
exec build/debunch "$@"
