#!/usr/bin/env bash
# Every output of `mpirun -n K biasreg run` (K = 1, 2, 3 oversubscribed, with 1
# and 2 threads) is byte-identical to the single-process, single-thread run's,
# timing fields aside: a paper config, a paper sweep, and a general sweep, each
# with small blocks so that every process gets several.  Processes on two
# vector math paths are refused.  Exits 77 (skipped)
# when MPI is not installed or the MPI plugin was not built.
# Usage: mpi_test.sh BIASREG SOURCE_DIR WORK_DIR
set -euo pipefail
exe="$1" source="$2" work="$3"
plugin="$(dirname "$exe")/libbiasreg_mpi.so"
if ! command -v mpirun >/dev/null || [ ! -f "$plugin" ]; then
  echo "skipped: needs mpirun and $plugin (apt-get install libopenmpi-dev openmpi-bin, then rebuild)"
  exit 77
fi
rm -rf "$work" && mkdir -p "$work" && cd "$work"
same="/usr/bin/python3 $source/tests/scale/same_outputs.py"

# A copy of a config with `block_trials = B` in its [run].
with_blocks() {
  sed "s/^\[run\]/[run]\nblock_trials = $2/" "$source/configs/$1" > "$3"
}
with_blocks paper.toml 16 paper.toml
with_blocks sweep_range.toml 8 sweep_range.toml
with_blocks sweep_reference_period.toml 2 sweep_reference_period.toml

check() {  # config, trials
  local name="${1%.toml}"
  "$exe" run "$1" --trials "$2" --threads 1 --out "$name.alone"
  for ranks in 1 2 3; do
    for threads in 1 2; do
      mpirun --allow-run-as-root --oversubscribe -n "$ranks" \
        "$exe" run "$1" --trials "$2" --threads "$threads" --out "$name.$ranks.$threads"
      $same "$name.alone" "$name.$ranks.$threads"
      # No process left anything beside DIR (a lock, a staging folder).
      if ls -A | grep -q '^\.'; then ls -A; echo "files left behind"; exit 1; fi
    done
  done
}
check paper.toml 200
check sweep_range.toml 40
check sweep_reference_period.toml 6

# A bad config: one message (from the first process), exit 2, nothing written.
printf '[run]\ntrials = 0\n' > bad.toml
set +e
mpirun --allow-run-as-root --oversubscribe -n 3 "$exe" run bad.toml --out bad > bad.out 2> bad.err
status=$?
set -e
[ "$status" -ne 0 ] || { echo "a bad config was accepted"; exit 1; }
[ "$(grep -c '^biasreg: ' bad.err)" -eq 1 ] || { cat bad.err; echo "not one message"; exit 1; }
grep -q "bad.toml:2: field 'run.trials'" bad.err || { cat bad.err; exit 1; }
[ ! -e bad ] || { echo "a bad config wrote its DIR"; exit 1; }

# An MPI job that must fail: `refused PATTERN DIR MPIRUN-ARGS...` runs it,
# and checks that it failed, printed PATTERN and wrote no DIR.
refused() {
  local pattern="$1" dir="$2"
  shift 2
  set +e
  mpirun --allow-run-as-root --oversubscribe "$@" > "$dir.out" 2> "$dir.err"
  local status=$?
  set -e
  [ "$status" -ne 0 ] || { cat "$dir.err"; echo "accepted: $*"; exit 1; }
  grep -q "$pattern" "$dir.err" || { cat "$dir.err"; exit 1; }
  [ ! -e "$dir" ] || { echo "a refused job wrote $dir: $*"; exit 1; }
}

# Processes on two vector math paths (BIASREG_VECTOR_MATH per process): the
# second says so and the run fails with nothing written.
if BIASREG_VECTOR_MATH=sse "$exe" run paper.toml --trials 16 --out sse.alone 2> sse.err; then
  refused "process 1 of 2: error: its vector math path is sse, the first process's scalar" mixed \
    -n 1 -x BIASREG_VECTOR_MATH=scalar "$exe" run paper.toml --trials 200 --threads 1 --out mixed \
    : -n 1 -x BIASREG_VECTOR_MATH=sse "$exe" run paper.toml --trials 200 --threads 1 --out mixed
else
  cat sse.err; echo "no sse vector math here: the mixed-path run is not tried"
fi

# A rank given another seed, other trials or another config text: it names
# what differs and the run fails with nothing written (it was merged silently).
sed 's/^seed = 2016$/seed = 7/' paper.toml > other.toml
differs="process 2 of 3: error: its \\(seed\\|trials\\|config text\\) is not the first process's"
for other in "paper.toml --seed 7 --trials 200" "paper.toml --trials 180" "other.toml --trials 200"; do
  # shellcheck disable=SC2086
  refused "$differs" differ -n 2 "$exe" run paper.toml --trials 200 --threads 1 --out differ \
    : -n 1 "$exe" run $other --threads 1 --out differ
done

# A rank alone with bad input (its own file): it says so, the first process
# ends the job as bad input, exit 2 (it waited for that rank's blocks for ever).
set +e
timeout 120 mpirun --allow-run-as-root --oversubscribe -n 2 "$exe" run paper.toml --trials 200 \
  --threads 1 --out own : -n 1 "$exe" run bad.toml --threads 1 --out own > own.out 2> own.err
status=$?
set -e
[ "$status" -ne 124 ] || { cat own.err; echo "a rank's own bad input hung the job"; exit 1; }
[ "$status" -eq 2 ] || { cat own.err; echo "a rank's own bad input: exit $status, not 2"; exit 1; }
grep -q "process 2 of 3: bad.toml:2: field 'run.trials'" own.err || { cat own.err; exit 1; }
grep -q "process 2 of 3: its input was refused" own.err || { cat own.err; exit 1; }
[ ! -e own ] || { echo "a job with a rank's bad input wrote its DIR"; exit 1; }

# SIGTERM to mpirun mid-run: every process stops, nothing is left.
mpirun --allow-run-as-root --oversubscribe -n 2 "$exe" run paper.toml --trials 2000000 \
  --threads 1 --out stopped 2> stopped.err &
pid=$!
sleep 2
kill -TERM "$pid"
set +e
wait "$pid"
status=$?
set -e
[ "$status" -ne 0 ] || { echo "a stopped run exited 0"; exit 1; }
grep -q "nothing was written" stopped.err || { cat stopped.err; exit 1; }
if ls -A | grep -q -e '^stopped$' -e '^\.stopped'; then ls -A; echo "a stopped run left files"; exit 1; fi
pgrep -f "biasreg run paper.toml --trials 2000000" && { echo "processes left running"; exit 1; }

echo "every output identical for 1-3 processes x 1-2 threads"
