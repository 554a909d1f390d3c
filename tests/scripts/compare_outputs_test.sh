#!/usr/bin/env bash
# scripts/compare_outputs.py: runs with two block sizes, or two vector math
# paths, agree within 1e-9; a number moved by 1e-6 relative, a changed text
# cell, a changed count, a NaN, a file in one folder only and other bytes are
# each reported with exit status 1; a folder that is not an output, 2.
# Usage: compare_outputs_test.sh BIASREG SOURCE_DIR WORK_DIR
set -euo pipefail
exe="$1" source="$2" work="$3"
rm -rf "$work" && mkdir -p "$work" && cd "$work"
compare="/usr/bin/python3 $source/scripts/compare_outputs.py"
for b in 16 32; do
  sed "s/^\[run\]/[run]\nblock_trials = $b/" "$source/configs/paper.toml" > paper$b.toml
  "$exe" run paper$b.toml --trials 96 --threads 1 --out run$b 2>/dev/null
done
expect() {  # expect STATUS ARGS...: compare_outputs exits with STATUS
  local want="$1"; shift
  local got=0
  $compare "$@" > log 2>&1 || got=$?
  cat log
  [ "$got" = "$want" ] || { echo "FAIL: exit $got, expected $want: $*"; exit 1; }
}
expect 0 run16 run16
grep -q '^0 numbers differ' log || { echo "FAIL: a folder against itself"; exit 1; }
blocks=(--ignore config --ignore config.toml --ignore block_trials)
expect 1 run16 run32                        # the config's name and block size differ
expect 0 run16 run32 "${blocks[@]}"         # merged in other blocks: last bits only

# Another vector math path (BIASREG_VECTOR_MATH): other last bits of the draws,
# within the tolerance, and summary.json names the path.
BIASREG_VECTOR_MATH=scalar "$exe" run paper16.toml --trials 96 --threads 1 --out scalar16 2>/dev/null
grep -q '"vector_math": "scalar"' scalar16/summary.json || { echo "FAIL: path not named"; exit 1; }
expect 0 run16 scalar16 --ignore vector_math --abs-tolerance 1e-11  # mean errors near 0

# One RMSE moved by 1e-6 relative.
cp -r run16 moved
/usr/bin/python3 - moved/stationary/rmse.csv <<'PY'
import sys
path = sys.argv[1]
rows = open(path).read().splitlines()
cells = rows[5].split(",")
cells[2] = repr(float(cells[2]) * (1 + 1e-6))
rows[5] = ",".join(cells)
open(path, "w").write("\n".join(rows) + "\n")
PY
expect 1 run16 moved
grep -q 'stationary/rmse.csv:6:rmse_range_m' log || { echo "FAIL: the moved number not named"; exit 1; }
expect 0 run16 moved --tolerance 1e-5

# A count in summary.json, a text cell, a missing file.
cp -r run16 count
sed -i '0,/"mean_iterations": [0-9.]*/s//"mean_iterations": 99.0/' count/summary.json
expect 1 run16 count
cp -r run16 text
sed -i '2s/wnls/wnlsx/' text/stationary/rmse.csv
expect 1 run16 text
grep -q mismatch log || { echo "FAIL: the text cell not reported"; exit 1; }
cp -r run16 missing
rm missing/cv/nees.csv
expect 1 run16 missing
expect 1 missing run16                      # the file only in the second folder
cp -r run16 nan
sed -i '3s/^\([^,]*,[^,]*\),[^,]*/\1,nan/' nan/stationary/rmse.csv
expect 1 run16 nan
expect 0 nan nan                            # nan equals nan
cp -r run16 extra-a && cp -r run16 extra-b
echo one > extra-a/notes.txt && echo two > extra-b/notes.txt
expect 1 extra-a extra-b
expect 0 extra-a extra-b --ignore notes.txt
# Absolute tolerance: a mean error near zero moved by 1e-12.
cp -r run16 near-zero
/usr/bin/python3 - near-zero/stationary/rmse.csv <<'PY'
import sys
path = sys.argv[1]
rows = open(path).read().splitlines()
cells = rows[5].split(",")
cells[4] = repr(float(cells[4]) + 1e-12)
rows[5] = ",".join(cells)
open(path, "w").write("\n".join(rows) + "\n")
PY
expect 1 run16 near-zero --tolerance 1e-15
expect 0 run16 near-zero --abs-tolerance 1e-11 --tolerance 1e-15
cp -r run16 key && sed -i '/"vector_math"/d' key/summary.json
expect 1 run16 key                          # a key in one summary only
expect 0 run16 key --ignore vector_math
expect 2 run16 no-such-folder
mkdir empty
expect 2 empty empty
cp -r run16 broken && echo '{' > broken/summary.json
expect 2 run16 broken
echo "compare_outputs: all cases behave"
