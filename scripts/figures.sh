#!/usr/bin/env bash
# Redraws the figures the README and docs/ show (plots/figures/*.png) from the
# current code: each from the config that makes it, with its trials and seed
# fixed here, drawn by plots/make_figures.py.  It does not build: give it the
# program.  About 4 minutes on 2 cores (most of it the four sweeps and the
# network hour's two trials, about 75 s with its figures and 3 GB).
#
# usage: ./scripts/figures.sh [BIASREG]   (default build/release/app/biasreg)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
exe="${1:-$root/build/release/app/biasreg}"
[ -x "$exe" ] || { echo "figures.sh: $exe: no such program (build it, or give its path)" >&2; exit 2; }
# shellcheck source=scripts/deps.sh
source "$root/scripts/deps.sh"
biasreg_install_deps plots
python="$(biasreg_plot_python)"
dest="$root/plots/figures"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

# run NAME CONFIG TRIALS SEED: the run's output in $work/NAME, its figures in $work/NAME/figures.
run() {
  local name="$1" config="$2" trials="$3" seed="$4" start=$SECONDS
  "$exe" run "$config" --trials "$trials" --seed "$seed" --out "$work/$name" > /dev/null
  "$python" "$root/plots/make_figures.py" "$work/$name" --out "$work/$name/figures" > /dev/null
  echo "figures.sh: $name ($trials trials, seed $seed): $((SECONDS - start)) s" >&2
}
# keep NAME FIGURE AS: one of a run's figures into plots/figures/AS.png.
keep() {
  cp "$work/$1/figures/$2.png" "$dest/$3.png"
}

run paper "$root/configs/paper.toml" 1000 2016
keep paper fig03_moments_cv fig03_moments_cv
keep paper fig09_rmse_cv fig09_rmse_cv

run atc "$root/configs/atc.toml" 200 4242
keep atc geometry_atc geometry_atc
keep atc errors_atc errors_atc

for sweep in bearing_bias gps range sigma_bearing; do
  run "sweep_$sweep" "$root/configs/sweep_$sweep.toml" 300 2016
  keep "sweep_$sweep" sweep_efficiency "sweep_${sweep}_efficiency"
done
keep sweep_bearing_bias sweep_nees sweep_bearing_bias_nees

run network_hour "$root/configs/network_hour.toml" 2 4711
keep network_hour geometry_hour geometry_network_hour
keep network_hour radars_hour radars_network_hour

echo "figures.sh: $(ls "$dest"/*.png | wc -l) figures in $dest ($SECONDS s)" >&2
