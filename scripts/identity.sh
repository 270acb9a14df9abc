#!/usr/bin/env bash
# identity.sh: "nothing changes for a user". Runs the same list of debunch commands with two
# binaries and compares every output file, every stdout and stderr and every exit status.
#
# Usage: scripts/identity.sh BASE [NEW]
#   BASE  a git commit (built once, cached in out/identity/base-<sha>/: a detached worktree
#         and its build/ directory, Release, debunch target only) or a debunch executable
#   NEW   a debunch executable (default build/debunch)
#   Either may be a wrapper script, if it execs debunch: serve is stopped with SIGTERM to
#   the process started.
#
# Each binary runs the list below from the same temporary working directory (so relative
# and absolute paths printed by debunch agree), called through the same symlink (so
# `Usage: .../debunch` agrees); the outputs then move to out/identity/base/ and
# out/identity/new/ (_log/ID.stdout, .stderr and .rc per command, the rest as written).
# scripts/identity_compare.py hashes every file of both trees (sha256, recursively) after
# removing only the fields listed below, prints each file that differs (with its first
# differing line) and a count, and leaves the canonical hashes in out/identity/
# {base,new}.sha256 and the canonical forms of differing files in out/identity/diff/.
# Exit status 0 only when every file matches: a command may fail, but then it must fail
# in both the same way (same status, same stderr); the summary lists such commands.
#
# What it runs: 98 commands, about 2 minutes per binary on 2 cores, 4 in all (reproduce
# --quick is about 55 s of each, 45 s of it matplotlib drawing figures):
#   - debunch --help, --version and every subcommand's --help (a new flag or a new version
#     number is a change a user sees, and shows here)
#   - simulate: every built-in scenario x none, schedule, headway, backward, two-way, mpc,
#     drl-robust (drl, holding-only, cruise-only and signal-only need a model file: run
#     once without one, an expected identical failure, and as drl with the model that the
#     PPO and ES runs below train)
#   - evaluate --seeds 3 on every built-in scenario, every controller that needs no model
#   - bound (seed 0) on every built-in scenario, same controllers (passenger mode has no
#     bound: beijing-line-16-crowded and -passengers fail in both, by design)
#   - train: PPO, 16 episodes of 4 per update; ES (--residual), 2 updates of 2 direction
#     pairs and 1 seed; both --workers 2 on beijing-line-16-train
#   - sweep stations.volume_cost=1,10, 2 seeds, with its figures
#   - benchmark: 2 built-in lines and 2 generated ones, 2 seeds, the bound on 1
#   - reproduce --quick --workers 2 (with its figures)
#   - import-gtfs --list of data/gtfs/usf-bullrunner, every route (A ... F, 20190520
#     07:00-10:00; route F fails in both: a segment too short), and the command in
#     scenarios/usf-bullrunner-d.toml's [source]
#   - sumo: mpc, seed 0, on scenarios/examples/sumo-tiny-ring.toml (the smallest line;
#     2 calibration rounds of 2 runs)
#   - serve (127.0.0.1, a free port, a fresh database) and replay of one line of
#     beijing-line-16 under mpc; then the line's events, state and line list read back
#     from the service; serve stopped with SIGTERM
#
# What it skips: wall time, clocks, the order of parallel workers and the port, nothing
# else (found by running the list twice with one binary and diffing the two trees). The
# arrays below list each field with the output it comes from. Not compared: serve's
# SQLite database (page layout; its content is compared as the events read back).
set -euo pipefail

# JSON keys dropped at any depth: none of the outputs holds a wall-time key.
SKIP_JSON_KEYS=()
# CSV columns dropped by header name: reproduce's timing.csv.
SKIP_CSV_COLUMNS=(seconds cpu_seconds)
# Markdown table columns dropped by header cell: reproduce's report.md (models table and
# the "Time" section).
SKIP_MD_COLUMNS=("training time" "wall (s)" "CPU (s)")
# Python regexes replaced by <masked> in every text file, stdout and stderr:
MASKS=(
  '[0-9.]+ steps/s'                          # train: progress and summary
  'ETA [0-9:-]+'                             # train: progress
  ' in [0-9.]+ s\b'                          # train, replay, reproduce: "... in 0.5 s"
  '[0-9.]+ decisions/s; latency .*; [0-9]+ retries'  # replay: throughput, latency, retries
  '^time: models .*$'                        # reproduce: the stdout timing summary
  '\([0-9.]+ s\.\)'                           # reproduce: report.md, time of each sweep
  'Run time: [0-9ms]+ wall'                   # benchmark: benchmark.md and stdout
  '(?<=lines evaluated, ).*$'                # benchmark: progress, time so far
  'generated on [0-9-]+ [0-9:]+ by'          # SUMO netconvert: when net.net.xml was made
  'listening on http://127\.0\.0\.1:[0-9]+'  # serve: the free port it got
)
# Lines dropped from stdout and stderr: progress lines whose presence or content depends
# on the clock or on which parallel task gets there first.
DROP_STREAM_LINES=(
  '^sweep \[.*\].*(left|elapsed)'            # sweep: progress bar
  '^reproduce: training: [0-9]+ of [0-9]+ models done'  # reproduce: 2 trainings race to each quarter
)
# Files whose lines are compared sorted: figures/plot.py draws in a pool of processes and
# logs each figure as it finishes.
SORT_LINES=(reproduce/figures/plot.log)
# Matplotlib (figures of sweep and reproduce) writes the date and random element ids into
# every SVG; both runs get the same settings that make them reproducible instead of
# masking them: SOURCE_DATE_EPOCH (the date) and svg.hashsalt (ids hashed from content).
export SOURCE_DATE_EPOCH=0

usage() { sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2; }
[ $# -ge 1 ] && [ $# -le 2 ] || usage

ROOT=$(cd "$(dirname "$0")/.." && pwd)
OUT=$ROOT/out/identity
mkdir -p "$OUT"
PY=/usr/bin/python3

# --- the two binaries --------------------------------------------------------------------
resolve_base() {
  local base=$1
  if [ -f "$base" ] && [ -x "$base" ]; then
    BASE_BIN=$(cd "$(dirname "$base")" && pwd)/$(basename "$base")
    return
  fi
  local sha
  sha=$(git -C "$ROOT" rev-parse --verify --quiet "$base^{commit}") ||
    { echo "identity: BASE '$base' is neither an executable nor a git commit" >&2; exit 2; }
  local dir=$OUT/base-$sha
  BASE_BIN=$dir/build/debunch
  if [ -x "$BASE_BIN" ]; then
    echo "identity: base $sha: reusing $BASE_BIN" >&2
    return
  fi
  if [ ! -d "$dir" ]; then
    echo "identity: base $sha: git worktree add --detach $dir" >&2
    git -C "$ROOT" worktree add --detach "$dir" "$sha" >&2
  fi
  echo "identity: base $sha: building (log: $dir/build.log)" >&2
  (cd "$dir" &&
    cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DDEBUNCH_BUILD_TESTS=OFF \
      -DDEBUNCH_BUILD_BENCH=OFF -DDEBUNCH_BUILD_PYTHON=OFF &&
    cmake --build build -j"$(nproc)" --target debunch) > "$dir/build.log" 2>&1 ||
    { tail -n 40 "$dir/build.log" >&2; echo "identity: building $sha failed" >&2; exit 2; }
}
resolve_base "$1"
NEW=${2:-$ROOT/build/debunch}
[ -f "$NEW" ] && [ -x "$NEW" ] || { echo "identity: NEW '$NEW' is not an executable" >&2; exit 2; }
NEW_BIN=$(cd "$(dirname "$NEW")" && pwd)/$(basename "$NEW")

TMP=$(mktemp -d /tmp/debunch-identity.XXXXXX)
SERVE_PID=
cleanup() {
  if [ -n "$SERVE_PID" ]; then kill "$SERVE_PID" 2>/dev/null || true; fi
  rm -rf "$TMP"
}
trap cleanup EXIT
echo "svg.hashsalt: debunch-identity" > "$TMP/matplotlibrc"
export MATPLOTLIBRC=$TMP/matplotlibrc

# --- the list ------------------------------------------------------------------------------
SCENARIOS=(beijing-line-16 beijing-line-16-train beijing-line-16-volume beijing-line-16-high-volume
  beijing-line-16-crowded beijing-line-16-passengers usf-bullrunner-d)
CONTROLLERS=(none schedule headway backward two-way mpc drl-robust)
CONTROLLER_LIST=$(IFS=,; echo "${CONTROLLERS[*]}")
FEED=$ROOT/data/gtfs/usf-bullrunner/bullrunner-gtfs.zip
DEBUNCH=$TMP/bin/debunch   # the symlink every command goes through

# run ID ARGS...: debunch ARGS, its stdout, stderr and exit status into _log/ID.*
run() {
  local id=$1; shift
  local rc=0
  "$DEBUNCH" "$@" > "_log/$id.stdout" 2> "_log/$id.stderr" < /dev/null || rc=$?
  echo "$rc" > "_log/$id.rc"
}

# serve + replay: the service's own stdout/stderr/rc too; the database stays in $TMP/scratch.
serve_replay() {
  local scratch=$TMP/scratch
  mkdir -p serve
  echo "identity-token" > serve/token
  "$DEBUNCH" serve --line L1=beijing-line-16 --controller mpc --db "$scratch/serve.db" \
    --token-file serve/token --host 127.0.0.1 --port 0 > _log/serve.stdout 2> _log/serve.stderr < /dev/null &
  SERVE_PID=$!
  local port= i
  for i in $(seq 100); do
    port=$(grep -o 'listening on http://127\.0\.0\.1:[0-9]*' _log/serve.stdout 2>/dev/null | sed 's/.*://') || true
    [ -n "$port" ] && break
    kill -0 "$SERVE_PID" 2>/dev/null || break
    sleep 0.1
  done
  if [ -n "$port" ]; then
    run replay replay --url "http://127.0.0.1:$port" --line L1 --scenario beijing-line-16 \
      --controller mpc --seed 0 --token-file serve/token
    # The decisions the service stored, read back: every event (paged), the state, the lines.
    "$PY" - "http://127.0.0.1:$port" serve <<'EOF' > _log/serve-read.stdout 2> _log/serve-read.stderr || true
import json, sys, urllib.request
url, out = sys.argv[1], sys.argv[2]
def get(path):
    with urllib.request.urlopen(url + path, timeout=30) as r:
        return json.loads(r.read().decode("utf-8"))
events, since = [], 0
while True:
    page = get("/v1/lines/L1/events?since=%d" % since)
    events += page["events"]
    if not page.get("more"):
        break
    since = page["next"]
for name, value in (("events", events), ("state", get("/v1/lines/L1/state")), ("lines", get("/v1/lines"))):
    with open("%s/%s.json" % (out, name), "w") as f:
        json.dump(value, f, indent=1)
print("read %d events" % len(events))
EOF
  else
    echo "serve printed no port" > _log/replay.stderr; echo 99 > _log/replay.rc
  fi
  local rc=0
  kill -TERM "$SERVE_PID" 2>/dev/null || true
  wait "$SERVE_PID" || rc=$?
  SERVE_PID=
  echo "$rc" > _log/serve.rc
}

run_all() {
  local s c r
  run help --help
  run version --version
  for c in simulate evaluate bound import-gtfs import-avl plot-line scenario sweep sumo benchmark \
    serve replay train reproduce; do
    run "help-$c" "$c" --help
  done
  for s in "${SCENARIOS[@]}"; do
    for c in "${CONTROLLERS[@]}"; do
      run "simulate-$s-$c" simulate --scenario "$s" --controller "$c" --out "simulate/$s/$c"
    done
    run "evaluate-$s" evaluate --scenario "$s" --controllers "$CONTROLLER_LIST" --seeds 3 \
      --threads 2 --out "evaluate/$s"
    run "bound-$s" bound --scenario "$s" --controllers "$CONTROLLER_LIST" --out "bound/$s"
  done
  run simulate-drl-no-model simulate --controller drl --out simulate/drl-no-model
  run train-ppo train --scenario beijing-line-16-train --episodes 16 --episodes-per-update 4 \
    --workers 2 --checkpoint-every 8 --out train/ppo
  run train-es train --scenario beijing-line-16-train --algorithm es --residual --es-updates 2 \
    --es-directions 2 --es-seeds 1 --workers 2 --out train/es
  run simulate-drl-ppo simulate --controller drl --model train/ppo/model.json --out simulate/drl-ppo
  run simulate-drl-es simulate --controller drl --model train/es/model.json --out simulate/drl-es
  run sweep sweep --scenario beijing-line-16 --set stations.volume_cost=1,10 --seeds 2 --threads 2 \
    --out sweep
  run benchmark benchmark --lines beijing-line-16,usf-bullrunner-d --generated 1000001:1000002 \
    --seeds 2 --bound-seeds 1 --threads 2 --out benchmark
  run reproduce reproduce --quick --workers 2 --out reproduce
  run gtfs-list import-gtfs --list "$FEED"
  mkdir -p gtfs
  for r in A B C D E F; do
    run "gtfs-$r" import-gtfs "$FEED" --route "$r" --date 20190520 --from 07:00 --to 10:00 \
      --out "gtfs/$r.toml"
  done
  run gtfs-usf-bullrunner-d import-gtfs "$FEED" --route D --date 20190520 --from 07:00 --to 10:00 \
    --direction 0 --demand-rate 0.01 --volume-cost 1 --signals-per-km 1 --speed-band 0.97,1.035 \
    --same-place-radius 150 --name usf-bullrunner-d --out gtfs/usf-bullrunner-d.toml
  run sumo sumo --scenario "$ROOT/scenarios/examples/sumo-tiny-ring.toml" --controller mpc --seed 0 \
    --calibration-rounds 2 --calibration-seeds 2 --out sumo
  serve_replay
}

# run_side NAME BINARY: the list in $TMP/w, then moved to out/identity/NAME
run_side() {
  local name=$1 bin=$2 start=$SECONDS
  rm -rf "$TMP/w" "$TMP/scratch" "$TMP/bin" "$OUT/$name"
  mkdir -p "$TMP/w/_log" "$TMP/scratch" "$TMP/bin"
  ln -s "$bin" "$DEBUNCH"
  echo "identity: running the list with $name ($bin)" >&2
  cd "$TMP/w"
  run_all
  cd "$ROOT"
  mv "$TMP/w" "$OUT/$name"
  local n failed
  n=$(find "$OUT/$name/_log" -name '*.rc' | wc -l)
  failed=$(grep -Lx 0 "$OUT/$name"/_log/*.rc | xargs -r -n1 basename | sed 's/\.rc$//' | tr '\n' ' ')
  echo "identity: $name: $n commands in $((SECONDS - start)) s; nonzero status: ${failed:-none}" >&2
}

START=$SECONDS
run_side base "$BASE_BIN"
run_side new "$NEW_BIN"

args=()
for k in "${SKIP_JSON_KEYS[@]}"; do args+=(--json-key "$k"); done
for c in "${SKIP_CSV_COLUMNS[@]}"; do args+=(--csv-column "$c"); done
for c in "${SKIP_MD_COLUMNS[@]}"; do args+=(--md-column "$c"); done
for m in "${MASKS[@]}"; do args+=(--mask "$m"); done
for d in "${DROP_STREAM_LINES[@]}"; do args+=(--drop-line "$d"); done
for g in "${SORT_LINES[@]}"; do args+=(--sort-lines "$g"); done
rm -rf "$OUT/diff" "$OUT/base.sha256" "$OUT/new.sha256"
status=0
"$PY" "$ROOT/scripts/identity_compare.py" "$OUT/base" "$OUT/new" "$OUT/cmp" "${args[@]}" || status=$?
mv "$OUT/cmp.base.sha256" "$OUT/base.sha256"
mv "$OUT/cmp.new.sha256" "$OUT/new.sha256"
[ -d "$OUT/cmp.diff" ] && mv "$OUT/cmp.diff" "$OUT/diff"
echo "identity: base $BASE_BIN, new $NEW_BIN; $((SECONDS - START)) s" >&2
if [ "$status" -eq 0 ]; then
  echo "identity: PASS: every output, stdout, stderr and exit status matches"
else
  echo "identity: FAIL (canonical forms of the differing files: $OUT/diff/)"
fi
exit "$status"
