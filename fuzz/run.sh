#!/usr/bin/env bash
# Fuzzes the input parsers with libFuzzer.
#
#   fuzz/run.sh [TARGET|all] [SECONDS] [-- LIBFUZZER_ARGS...]
#
# TARGET: scenario | trace | empirical | model | checkpoint | gtfs_csv | request | gtfs_rt | all (default all); SECONDS per target
# (default 60). Builds build-fuzz (preset `fuzz`, clang + libclang-rt-14-dev) if needed.
# The seed corpus fuzz/corpus/<target>/ is read-only; the working corpus grows in
# build-fuzz/corpus/<target>/ and survives between runs. A crash, leak, timeout or
# out-of-memory input is written to build-fuzz/findings/<target>/ and the script exits 1;
# turn each into a file in tests/bad_inputs/ (and a case in tests/apps/bad_input_test.cpp).
#
# Examples: fuzz/run.sh all 30 (CI); fuzz/run.sh scenario 1800 (30 minutes);
#           fuzz/run.sh model 600 -- -jobs=2 -workers=2
# Reproduce one finding: build-fuzz/fuzz/fuzz_<target> build-fuzz/findings/<target>/crash-...
set -uo pipefail
cd "$(dirname "$0")/.."

target=${1:-all}
seconds=${2:-60}
shift $(( $# >= 2 ? 2 : $# ))
[ "${1:-}" = "--" ] && shift
extra=("$@")

all=(scenario trace empirical model checkpoint gtfs_csv request gtfs_rt)
case "$target" in
  all) targets=("${all[@]}") ;;
  scenario|trace|empirical|model|checkpoint|gtfs_csv|request|gtfs_rt) targets=("$target") ;;
  *) echo "usage: fuzz/run.sh [scenario|trace|empirical|model|checkpoint|gtfs_csv|request|gtfs_rt|all] [SECONDS] [-- LIBFUZZER_ARGS]" >&2; exit 2 ;;
esac
[[ "$seconds" =~ ^[0-9]+$ ]] || { echo "fuzz/run.sh: SECONDS must be a whole number, got '$seconds'" >&2; exit 2; }

if [ ! -f build-fuzz/build.ninja ]; then
  cmake --preset fuzz > build-fuzz.log 2>&1 || { cat build-fuzz.log; exit 1; }
fi
cmake --build --preset fuzz > build-fuzz.log 2>&1 || { tail -n 60 build-fuzz.log; exit 1; }
rm -f build-fuzz.log

# Inputs far larger than any seed add nothing but time; the scenario seeds are ~2 kB.
declare -A max_len=([scenario]=16384 [trace]=4096 [empirical]=4096 [model]=16384 [checkpoint]=16384 [gtfs_csv]=8192 [request]=4096 [gtfs_rt]=4096)
declare -A dict=([scenario]=fuzz/scenario.dict [trace]=fuzz/trace.dict [empirical]=fuzz/trace.dict
                 [model]=fuzz/model.dict [checkpoint]=fuzz/model.dict [gtfs_csv]=fuzz/gtfs.dict
                 [request]=fuzz/request.dict [gtfs_rt]=fuzz/gtfs_rt.dict)

export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=0}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"

status=0
summary=()
for t in "${targets[@]}"; do
  work=build-fuzz/corpus/$t
  findings=build-fuzz/findings/$t
  mkdir -p "$work" "$findings"
  log=build-fuzz/fuzz-$t.log
  echo "fuzz: $t for ${seconds}s (log $log)"
  start=$(date +%s)
  # -timeout: one input may take at most 10 s (a hang); -rss_limit_mb / -malloc_limit_mb:
  # a file that makes the parser allocate more than 2 GB is a finding (a missing limit).
  build-fuzz/fuzz/fuzz_"$t" "$work" "fuzz/corpus/$t" \
    -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=2048 \
    -max_len="${max_len[$t]}" -dict="${dict[$t]}" -artifact_prefix="$findings/" \
    -print_final_stats=1 "${extra[@]}" > "$log" 2>&1
  rc=$?
  took=$(( $(date +%s) - start ))
  execs=$(grep -ao 'stat::number_of_executed_units: *[0-9]*' "$log" | tail -n 1 | grep -o '[0-9]*$')
  cov=$(grep -ao 'cov: [0-9]*' "$log" | tail -n 1 | grep -o '[0-9]*$')
  if [ $rc -eq 0 ]; then
    summary+=("  $t: ok, ${took}s, ${execs:-?} inputs, coverage ${cov:-?} edges, corpus $(ls "$work" | wc -l) files")
  else
    status=1
    summary+=("  $t: FAILED after ${took}s (exit $rc), see $log and $findings/")
    grep -aE 'ERROR:|invariant violated|runtime error|SUMMARY|Test unit written' "$log" | head -n 8 | sed 's/^/    /'
  fi
done
echo "fuzz summary:"
printf '%s\n' "${summary[@]}"
exit $status
