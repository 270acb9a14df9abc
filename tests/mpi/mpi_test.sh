#!/usr/bin/env bash
# The MPI build run as `mpirun -np 2`: sweep, evaluate and train give the same bytes as
# one process, rank 0 alone writes, and an error ends every rank with its message.
# Usage: tests/mpi/mpi_test.sh BUILD/debunch   (CTest runs it when the build has MPI)
set -euo pipefail
exe=$1
dir=$(mktemp -d "${TMPDIR:-/tmp}/debunch-mpi-test-XXXXXX")
trap 'rm -rf "$dir"' EXIT
mpi=(mpirun -np 2 --oversubscribe)
[ "$(id -u)" -eq 0 ] && mpi+=(--allow-run-as-root)
# Open MPI's leaks are not ours: in an ASan build this test checks memory errors but not
# leaks. Most of Open MPI's allocations at exit come from components it has unloaded
# (dlclose), which LeakSanitizer reports as "<unknown module>", so a suppression list
# cannot name them; every code path of debunch run here is also leak-checked by the
# one-process tests.
export ASAN_OPTIONS="${ASAN_OPTIONS:+$ASAN_OPTIONS:}detect_leaks=0"
fail() { echo "FAIL: $*" >&2; exit 1; }
same() { cmp "$1" "$2" || fail "$1 and $2 differ"; }

# sweep: 2 x 2 points, 3 seeds (seed blocks split across ranks), and its point files.
sweep=(sweep --scenario beijing-line-16-train -c none,headway -S 3 --threads 1 --no-figures
       --set stations.signals=0,2 --set disturbance.delay.std=5,15)
"$exe" "${sweep[@]}" --out "$dir/sweep1" >/dev/null
"${mpi[@]}" "$exe" "${sweep[@]}" --out "$dir/sweep2" >"$dir/sweep2.log" 2>&1 || { cat "$dir/sweep2.log"; fail "mpirun sweep"; }
grep -q "on 2 processes" "$dir/sweep2.log" || fail "the sweep did not run on 2 ranks: $(cat "$dir/sweep2.log")"
[ "$(grep -c '^wrote' "$dir/sweep2.log")" -eq 1 ] || fail "not rank 0 alone printed"
for f in sweep.csv sweep_seeds.csv points/000000.csv points/000003.csv; do same "$dir/sweep1/$f" "$dir/sweep2/$f"; done
ls "$dir/sweep2" | grep -q tmp && fail "temporary files left"

# sweep --resume on 2 ranks after a kill (points removed) gives the same files.
rm "$dir/sweep2/points/000001.csv" "$dir/sweep2/points/000002.csv" "$dir/sweep2/sweep.csv"
"${mpi[@]}" "$exe" "${sweep[@]}" --out "$dir/sweep2" --resume >"$dir/resume.log" 2>&1 || { cat "$dir/resume.log"; fail "resume"; }
grep -q "2 of 4 points resumed" "$dir/resume.log" || fail "resume: $(cat "$dir/resume.log")"
same "$dir/sweep1/sweep.csv" "$dir/sweep2/sweep.csv"

# evaluate: 5 seeds over 2 ranks (3 + 2).
ev=(evaluate --scenario beijing-line-16-train -c none,schedule,headway -S 5 --seed 7 --threads 1)
"$exe" "${ev[@]}" --out "$dir/ev1" >/dev/null
"${mpi[@]}" "$exe" "${ev[@]}" --out "$dir/ev2" >/dev/null 2>&1 || fail "mpirun evaluate"
for f in evaluation.csv evaluation_seeds.csv evaluation.md; do same "$dir/ev1/$f" "$dir/ev2/$f"; done

# benchmark: 2 lines, 3 seeds (seed blocks split), the bound on 2 (line, seed) pairs, one per rank (none in passenger mode).
bm=(benchmark --generated 1000001 --lines beijing-line-16-train,beijing-line-16-passengers -c none,mpc -S 3 --bound-seeds 2 --threads 1)
"$exe" "${bm[@]}" --out "$dir/bm1" >/dev/null 2>&1
"${mpi[@]}" "$exe" "${bm[@]}" --out "$dir/bm2" >/dev/null 2>&1 || fail "mpirun benchmark"
same "$dir/bm1/benchmark.csv" "$dir/bm2/benchmark.csv"

# train: 12 episodes in updates of 4 (2 per rank), model and logs bit for bit.
tr=(train --scenario beijing-line-16-train --episodes 12 --episodes-per-update 4 --workers 1 -q --checkpoint-every 4)
"$exe" "${tr[@]}" --out "$dir/tr1" >/dev/null 2>&1
"${mpi[@]}" "$exe" "${tr[@]}" --out "$dir/tr2" >/dev/null 2>&1 || fail "mpirun train"
for f in model.json rewards.csv checkpoint.json; do same "$dir/tr1/$f" "$dir/tr2/$f"; done

# An error ends every rank, with the message and a failing exit status.
set +e
"${mpi[@]}" "$exe" "${sweep[@]}" --set service.headway=300,-1 --out "$dir/bad" >"$dir/bad.log" 2>&1
status=$?
set -e
[ "$status" -ne 0 ] || fail "a bad point under mpirun exited 0"
grep -q "debunch: sweep point .*service.headway=-1" "$dir/bad.log" || fail "no message: $(cat "$dir/bad.log")"
[ ! -e "$dir/bad/sweep.csv" ] || fail "a failed sweep wrote sweep.csv"
# An error on rank 0 alone (it writes the point files; --out is under a regular file)
# while rank 1 waits for it: both end, with the message.
touch "$dir/afile"
set +e
timeout 120 "${mpi[@]}" "$exe" "${sweep[@]}" --out "$dir/afile/out" >"$dir/bad0.log" 2>&1
status=$?
set -e
[ "$status" -ne 0 ] && [ "$status" -ne 124 ] || fail "an error on rank 0 alone: exit status $status"
grep -q "debunch: .*afile" "$dir/bad0.log" || fail "no message: $(cat "$dir/bad0.log")"
echo "mpi_test: sweep, resume, evaluate, benchmark and train on 2 ranks match one process; errors end every rank"
