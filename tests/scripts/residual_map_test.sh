#!/usr/bin/env bash
# plots/residual_map.py (DESIGN D6) on what `estimate --residuals` writes: a
# croatia trial, then the same trial with one radar's azimuths given a sine
# of themselves (an error the model lacks): the map is drawn for both, and
# the largest |z| it prints is below 4.5 for the clean trial and beyond 8 for
# the wobbling radar.  Usage: residual_map_test.sh BIASREG SOURCE_DIR WORK_DIR
set -euo pipefail
exe="$1" source="$2" work="$3"
rm -rf "$work" && mkdir -p "$work" && cd "$work"
python=/usr/bin/python3
"$exe" simulate "$source/configs/croatia.toml" --out sim > /dev/null
"$exe" estimate --config sim/sensors.toml --input sim/reports.csv --residuals clean.csv > /dev/null
$python - <<'PY'
import csv, math
rows = list(csv.DictReader(open("sim/reports.csv")))
az = [k for k in rows[0] if k.startswith("azimuth")][0]
for r in rows:
    if r["sensor"] == "sljeme" and r[az]:
        a = float(r[az])
        r[az] = repr((a + 0.15 * math.sin(math.radians(2 * a))) % 360.0)
with open("wobbly.csv", "w", newline="") as f:
    w = csv.DictWriter(f, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
PY
"$exe" estimate --config sim/sensors.toml --input wobbly.csv --residuals wobbly_res.csv > /dev/null
$python "$source/plots/residual_map.py" clean.csv --out clean.png > clean.txt
$python "$source/plots/residual_map.py" wobbly_res.csv --out wobbly.png > wobbly.txt
cat clean.txt wobbly.txt
[ -s clean.png ] && [ -s wobbly.png ] || { echo "FAIL: no figure"; exit 1; }
largest() { grep "^$1:" "$2" | sed 's/.*largest |z| \([0-9.]*\).*/\1/'; }
for radar in sljeme ucka psunj; do
  awk -v z="$(largest $radar clean.txt)" 'BEGIN { exit !(z < 4.5) }' ||
    { echo "FAIL: clean $radar shows structure"; exit 1; }
done
awk -v z="$(largest sljeme wobbly.txt)" 'BEGIN { exit !(z > 8) }' ||
  { echo "FAIL: the wobble does not show"; exit 1; }
echo "residual_map_test: ok"
