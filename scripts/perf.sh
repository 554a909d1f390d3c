#!/usr/bin/env bash
# Measures the numbers of the README's Performance section on this machine:
# the paper run at 1 and 2 threads (best of 3, whole process) against the
# NumPy/SciPy peer in the same session, peak memory, and scaling in trials and
# steps.  usage: ./scripts/perf.sh [PEER_SCRIPT]   (default ../shared/peers/scipy_mc.py)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck source=scripts/deps.sh
source "$root/scripts/deps.sh"
biasreg_install_deps build peer
peer="${1:-$root/../shared/peers/scipy_mc.py}"
cmake --preset release -S "$root" --log-level=WARNING >/dev/null
cmake --build --preset release -j"$(nproc)" --target biasreg -- --no-print-directory -s
exe="$root/build/release/app/biasreg"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

# Whole-process wall seconds of `biasreg run` (start to exit), best of 3.
best_of_3() {
  local best=""
  for _ in 1 2 3; do
    local t
    local start end
    start=$(date +%s.%N)
    "$exe" run "$@" --out "$work/out" 2>/dev/null
    end=$(date +%s.%N)
    t=$(awk -v a="$start" -v b="$end" 'BEGIN { printf "%.4f", b - a }')
    best=$(awk -v a="$t" -v b="${best:-1e9}" 'BEGIN { print (a < b) ? a : b }')
  done
  echo "$best"
}

if [ -f "$peer" ]; then
  peer_rate=$(/usr/bin/python3 "$peer" 20 | sed -n 's/.*trials_per_s=\([0-9.]*\).*/\1/p')
else
  peer_rate=""
fi
echo "| measurement | value |"
echo "|---|---|"
[ -n "$peer_rate" ] && echo "| SciPy peer, 20 trials x 3 targets | ${peer_rate} trials/s |"
for threads in 1 2; do
  t=$(best_of_3 "$root/configs/paper.toml" --trials 1000 --threads "$threads")
  rate=$(awk -v t="$t" 'BEGIN { printf "%.0f", 3000 / t }')
  line="| paper run, 3 x 1000 trials, $threads thread(s), best of 3 | ${t} s = ${rate} trials/s"
  [ -n "$peer_rate" ] && line+=" = $(awk -v r="$rate" -v p="$peer_rate" 'BEGIN { printf "%.0f", r / p }')x the peer"
  echo "$line |"
  eval "rate_$threads=$rate"
done
echo "| 2 threads / 1 thread | $(awk -v a="$rate_2" -v b="$rate_1" 'BEGIN { printf "%.2f", a / b }')x |"
for trials in 1000 10000; do
  /usr/bin/time -f "%M" -o "$work/memory" "$exe" run "$root/configs/paper.toml" --trials "$trials" \
    --out "$work/out" 2>/dev/null
  kb=$(cat "$work/memory")
  echo "| peak memory (max RSS), $trials trials | $(awk -v k="$kb" 'BEGIN { printf "%.1f", k / 1024 }') MB |"
done
for trials in 2000 4000 8000 16000; do
  echo "| wall time, $trials trials, 2 threads | $(best_of_3 "$root/configs/paper.toml" --trials "$trials") s |"
done
for steps in 50 500 5000; do
  sed "s/^steps = 50/steps = $steps/" "$root/configs/paper.toml" > "$work/steps.toml"
  echo "| wall time, 1000 trials x $steps steps, 2 threads | $(best_of_3 "$work/steps.toml" --trials 1000) s |"
done
