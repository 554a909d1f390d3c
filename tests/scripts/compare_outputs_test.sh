#!/usr/bin/env bash
# scripts/compare_outputs.py: runs with two block sizes agree within 1e-9 (and
# not bit for bit); a number moved by 1e-6 relative, a changed text cell, a
# changed count and a missing file are each reported with exit status 1.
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
blocks=(--ignore config --ignore block_trials)
expect 1 run16 run32                        # the config's name and block size differ
expect 0 run16 run32 "${blocks[@]}"         # merged in other blocks: last bits only
grep -q '^0 numbers differ' log && { echo "FAIL: block sizes gave the same bits"; exit 1; }
expect 1 run16 run32 "${blocks[@]}" --tolerance 0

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
expect 2 run16 no-such-folder
echo "compare_outputs: all cases behave"
