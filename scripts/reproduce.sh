#!/usr/bin/env bash
# Reproduces the paper: installs what is missing, builds Release, runs
# configs/paper.toml into OUT (default results/) and draws Figures 1-10 there.
# usage: ./scripts/reproduce.sh [OUT] [extra `biasreg run` options, e.g. --threads 2]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck source=scripts/deps.sh
source "$root/scripts/deps.sh"
biasreg_install_deps build plots
out="${1:-results}"
shift || true
python="$(biasreg_plot_python)"

cmake --preset release -S "$root" --log-level=WARNING >/dev/null
cmake --build --preset release -j"$(nproc)" --target biasreg -- --no-print-directory -s
"$root/build/release/app/biasreg" run "$root/configs/paper.toml" --out "$out" "$@"
"$python" "$root/plots/make_figures.py" "$out" --out "$out" >/dev/null
"$python" "$root/plots/results_table.py" "$out" > "$out/results.md"
cat "$out/results.md"
echo "biasreg: figures in $out/ ($(ls "$out"/*.png | wc -l) PNG), table in $out/results.md, data in $out/<scenario>/*.csv"
