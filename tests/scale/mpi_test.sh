#!/usr/bin/env bash
# Every output of `mpirun -n K biasreg run` (K = 1, 2, 3 oversubscribed, with 1
# and 2 threads) is byte-identical to the single-process, single-thread run's,
# timing fields aside: a paper config, a paper sweep, and a general sweep, each
# with small blocks so that every process gets several.  Exits 77 (skipped)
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
echo "every output identical for 1-3 processes x 1-2 threads"
