#!/usr/bin/env bash
# The quality gates, beyond the normal tests (scripts/test.sh):
#
#   asan  ASan + UBSan build (preset asan: clang, -O1, assertions on) and the whole test suite
#   tsan  TSan build (preset tsan) and the multi-threaded tests (evaluation over seeds,
#         the DPPO trainer and PPO, reproduce): the filter of test preset tsan
#   fuzz  every libFuzzer target (preset fuzz) for FUZZ_SECONDS each (default 30)
#   tidy  clang-tidy (.clang-tidy) over src/ and include/; any warning fails
#
#   scripts/check.sh              # all four, in that order
#   scripts/check.sh fuzz tidy    # some of them
#   FUZZ_SECONDS=300 scripts/check.sh fuzz
#
# Build trees: build-asan, build-tsan, build-fuzz, build-tidy (logs in each as check-*.log).
# Every step runs even when an earlier one failed; the summary lists each with its time,
# and the exit status is 1 when any failed. On 2 cores it took 14 minutes from clean trees
# (835 s: asan 162 s build + 66 s tests, tsan 141 + 44 s, fuzz 110 s build + 5 x 32 s,
# tidy 153 s), a few minutes when the trees are up to date.
set -uo pipefail
cd "$(dirname "$0")/.."

jobs=${JOBS:-$(nproc)}
fuzz_seconds=${FUZZ_SECONDS:-30}
steps=("$@")
[ ${#steps[@]} -eq 0 ] && steps=(asan tsan fuzz tidy)
for s in "${steps[@]}"; do
  case "$s" in asan|tsan|fuzz|tidy) ;; *) echo "usage: scripts/check.sh [asan] [tsan] [fuzz] [tidy]" >&2; exit 2 ;; esac
done

# --- tools (Debian 12 packages; installed like scripts/setup.sh does when missing) ---------
need=()
command -v clang++ > /dev/null || need+=(clang)
command -v ninja > /dev/null || need+=(ninja-build)
command -v clang-tidy-14 > /dev/null || need+=(clang-tidy-14)
command -v timeout > /dev/null || need+=(coreutils)
ls /usr/lib/llvm-14/lib/clang/*/lib/linux/libclang_rt.fuzzer-x86_64.a > /dev/null 2>&1 || need+=(libclang-rt-14-dev)
if [ ${#need[@]} -gt 0 ]; then
  echo "check: installing ${need[*]}"
  sudo_cmd=()
  [ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
  export DEBIAN_FRONTEND=noninteractive
  { "${sudo_cmd[@]}" apt-get update -qq && "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${need[@]}"; } ||
    { echo "check: cannot install ${need[*]}" >&2; exit 1; }
fi
bash scripts/setup.sh || exit 1

summary=()
failed=0
t_all=$(date +%s)

# run NAME LOG COMMAND...: runs a command with its output in LOG, records the outcome.
run() {
  local name=$1 log=$2
  shift 2
  local t0
  t0=$(date +%s)
  echo "check: $name ..."
  if "$@" > "$log" 2>&1; then
    summary+=("$(printf '  %-34s ok      %4ds' "$name" $(( $(date +%s) - t0 )))")
    return 0
  fi
  failed=1
  summary+=("$(printf '  %-34s FAILED  %4ds  (log: %s)' "$name" $(( $(date +%s) - t0 )) "$log")")
  echo "check: $name FAILED; last lines of $log:"
  tail -n 30 "$log" | sed 's/^/    /'
  return 1
}

configure_and_build() {  # PRESET
  cmake --preset "$1" && cmake --build --preset "$1" -j "$jobs"
}

for step in "${steps[@]}"; do
  case "$step" in
    asan)
      mkdir -p build-asan
      run "asan: build" build-asan/check-build.log configure_and_build asan &&
        run "asan: all tests (ASan+UBSan)" build-asan/check-test.log ctest --preset asan -j "$jobs"
      ;;
    tsan)
      mkdir -p build-tsan
      run "tsan: build" build-tsan/check-build.log configure_and_build tsan &&
        run "tsan: multi-threaded tests" build-tsan/check-test.log ctest --preset tsan -j "$jobs"
      ;;
    fuzz)
      mkdir -p build-fuzz
      run "fuzz: build" build-fuzz/check-build.log configure_and_build fuzz &&
        for t in scenario trace empirical model checkpoint gtfs_csv request gtfs_rt; do
          run "fuzz: $t (${fuzz_seconds}s)" build-fuzz/check-fuzz-$t.log fuzz/run.sh "$t" "$fuzz_seconds"
        done
      ;;
    tidy)
      mkdir -p build-tidy
      tidy() {
        cmake --preset tidy || return 1
        # The generated GTFS-realtime header that src/serve/gtfs_rt.cpp includes (not checked itself).
        cmake --build build-tidy --target debunch_gtfs_rt_generated || return 1
        run-clang-tidy-14 -p build-tidy -quiet -j "$jobs" "$PWD/src/.*\\.cpp\$" > build-tidy/tidy-raw.log 2>&1
        sed 's/\x1b\[[0-9;]*m//g' build-tidy/tidy-raw.log > build-tidy/tidy.log
        local n
        n=$(grep -cE '(warning|error): ' build-tidy/tidy.log)
        grep -E '(warning|error): ' build-tidy/tidy.log | sort -u
        echo "clang-tidy: $n warnings (full output: build-tidy/tidy.log)"
        [ "$n" -eq 0 ]
      }
      run "tidy: clang-tidy src/ include/" build-tidy/check-tidy.log tidy
      ;;
  esac
done

echo
echo "check summary ($(( $(date +%s) - t_all ))s in all):"
printf '%s\n' "${summary[@]}"
[ $failed -eq 0 ] && echo "check: all passed" || echo "check: FAILED"
exit $failed
