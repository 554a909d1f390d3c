#!/usr/bin/env bash
# `biasreg run --checkpoint FILE`: a run killed with SIGKILL after a checkpoint
# and started again with the same FILE ends with outputs byte-identical to an
# uninterrupted run's (timing fields aside), with other threads (and, when MPI
# is built, under mpirun); a checkpoint of another run, or a damaged one, is
# refused with exit status 2 and nothing written.
# Usage: checkpoint_test.sh BIASREG SOURCE_DIR WORK_DIR
set -euo pipefail
exe="$1" source="$2" work="$3"
rm -rf "$work" && mkdir -p "$work" && cd "$work"
same="/usr/bin/python3 $source/tests/scale/same_outputs.py"
sed "s/^\[run\]/[run]\nblock_trials = 100/" "$source/configs/paper.toml" > paper.toml
trials=60000  # 1800 blocks of 100: seconds of work, so that the kill lands midway
run=("$exe" run paper.toml --trials "$trials" --threads 1)

"${run[@]}" --out whole

# Killed once the checkpoint holds some blocks but not all.
merged() { sed -n 's/^merged \([0-9]*\) of \([0-9]*\)$/\1 \2/p' ck 2>/dev/null || true; }
"${run[@]}" --out resumed --checkpoint ck --checkpoint-every 0.05 &
pid=$!
for _ in $(seq 2000); do
  read -r done total <<<"$(merged)" || true
  [ -n "${done:-}" ] && [ "$done" -gt 0 ] && break
  sleep 0.01
done
kill -KILL "$pid"
wait "$pid" && { echo "the run ended before it was killed"; exit 1; } || true
read -r done total <<<"$(merged)"
echo "killed with $done of $total blocks in the checkpoint"
[ "$done" -gt 0 ] && [ "$done" -lt "$total" ] || { echo "no midway checkpoint"; exit 1; }
[ ! -e resumed ] || { echo "a killed run left its DIR"; exit 1; }

ls -A | grep -q '^\.resumed\.partial-' || { echo "the killed run left no staging folder?"; }
cp ck ck.midway
"$exe" run paper.toml --trials "$trials" --threads 2 --out resumed --checkpoint ck
$same whole resumed
# The resumed run removed what the killed one left beside DIR and FILE.
if ls -A | grep -q -e '^\.resumed\.partial-' -e '^ck\.partial-' -e '^ck\.lock$'; then
  ls -A; echo "leftovers of the killed run"; exit 1
fi

# SIGTERM saves what is merged at once (not only every --checkpoint-every).
"${run[@]}" --out termed --checkpoint ck.term --checkpoint-every 1000 2> term.err &
pid=$!
sleep 1
kill -TERM "$pid"
wait "$pid" && { echo "the run ended before SIGTERM"; exit 1; } || true
grep -q "the checkpoint keeps the work done" term.err || { cat term.err; exit 1; }
sed -n 's/^merged \([0-9]*\) of .*/\1/p' ck.term | grep -q '^[1-9]' ||
  { echo "SIGTERM saved no block"; exit 1; }
"$exe" run paper.toml --trials "$trials" --threads 1 --out termed --checkpoint ck.term
$same whole termed

# Under mpirun from the same midway checkpoint, when MPI is built.
if command -v mpirun >/dev/null && [ -f "$(dirname "$exe")/libbiasreg_mpi.so" ]; then
  cp ck.midway ck.mpi
  mpirun --allow-run-as-root --oversubscribe -n 3 "$exe" run paper.toml --trials "$trials" \
    --threads 1 --out resumed.mpi --checkpoint ck.mpi
  $same whole resumed.mpi
fi

# Refused: another run's checkpoint (other trials), and a damaged one.
refused() {  # message, then the command
  local expect="$1"
  shift
  set +e
  "$@" > out.txt 2> err.txt
  local status=$?
  set -e
  [ "$status" -eq 2 ] || { cat err.txt; echo "exit $status, not 2"; exit 1; }
  grep -q "$expect" err.txt || { cat err.txt; echo "no '$expect'"; exit 1; }
  [ ! -e refused ] || { echo "a refused run wrote its DIR"; exit 1; }
  [ "$(wc -l < err.txt)" -eq 1 ] || { cat err.txt; echo "not one line"; exit 1; }
}
cp ck.midway ck.other
refused "is a checkpoint of another run" \
  "$exe" run paper.toml --trials 50000 --out refused --checkpoint ck.other
cmp ck.midway ck.other  # left as it was
sed 's/^seed = 2016$/seed = 7/' paper.toml > other_seed.toml
refused "is a checkpoint of another run" \
  "$exe" run other_seed.toml --trials "$trials" --out refused --checkpoint ck.other
refused "is inside --out" \
  "$exe" run paper.toml --trials "$trials" --out refused --checkpoint refused/ck
refused "must be a number of seconds" \
  "$exe" run paper.toml --out refused --checkpoint ck.other --checkpoint-every nan
# The vector math path: a bad BIASREG_VECTOR_MATH, and a checkpoint of another path.
refused "field 'BIASREG_VECTOR_MATH': 'avx3' is not one of scalar, sse, avx2" \
  env BIASREG_VECTOR_MATH=avx3 "$exe" run paper.toml --trials "$trials" --out refused
math="$(sed -n 's/^math //p' ck.midway)"
if [ "$math" != scalar ]; then
  refused "with $math vector math" env BIASREG_VECTOR_MATH=scalar \
    "$exe" run paper.toml --trials "$trials" --out refused --checkpoint ck.other
else
  echo "only the scalar vector math here: the other-path refusal is not tried"
fi
head -c 2000 ck.midway > ck.short
refused "is not a whole biasreg checkpoint" \
  "$exe" run paper.toml --trials "$trials" --out refused --checkpoint ck.short
echo "resumed runs identical; mismatched and damaged checkpoints refused"
