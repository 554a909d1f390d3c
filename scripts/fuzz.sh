#!/usr/bin/env bash
# Installs what is missing, builds the libFuzzer targets (CMake preset `fuzz`:
# clang++, address and undefined-behaviour sanitizers) and runs each one for
# SECONDS_PER_TARGET (default 15, about a minute and a quarter for the five) from a fresh copy
# of its seed corpus, so the repository is never modified.
# Usage: scripts/fuzz.sh [SECONDS_PER_TARGET]
# Exit status 1 on any finding (a crash, a sanitizer report, an exception other
# than InputError, an input slower than 10 s or above 2 GB); the input is kept
# in build/fuzz/findings/ and the report printed.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
seconds="${1:-15}"
if ! [[ "$seconds" =~ ^[1-9][0-9]*$ ]]; then
  echo "usage: scripts/fuzz.sh [SECONDS_PER_TARGET] (a whole number >= 1)" >&2
  exit 2
fi
# shellcheck source=scripts/deps.sh
source "$root/scripts/deps.sh"
biasreg_install_deps build fuzz

cmake --preset fuzz -S "$root" --log-level=WARNING >/dev/null
cmake --build --preset fuzz -j"$(nproc)" -- --no-print-directory -s

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
findings="$root/build/fuzz/findings"
mkdir -p "$findings"
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1}"

status=0
for target in asterix observation_csv report_csv run_config sensors_config; do
  corpus="$work/$target"
  mkdir -p "$corpus"
  cp "$root/fuzz/corpus/$target/"* "$corpus/"
  case "$target" in
    observation_csv) cp "$root"/tests/data/*.csv "$corpus/" ;;
    # Every config but the hour of a network: a size case, whose load (the
    # traffic drawn, the hour's schedule) takes longer than an input may
    # here; its keys are traffic.toml's, which is in.
    run_config | sensors_config)
      cp "$root"/configs/*.toml "$corpus/"
      rm -f "$corpus/network_hour.toml"
      ;;
  esac
  log="$work/$target.log"
  if "$root/build/fuzz/fuzz/${target}_fuzz" -max_total_time="$seconds" -timeout=10 \
      -rss_limit_mb=2048 -print_final_stats=1 -artifact_prefix="$findings/${target}-" \
      "$corpus" >"$log" 2>&1; then
    runs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$log")"
    echo "biasreg: fuzz ${target}: ${runs:-?} inputs in ${seconds} s, no finding"
  else
    echo "biasreg: fuzz ${target}: FINDING (input kept in $findings/):" >&2
    grep -v '^#' "$log" | tail -n 60 >&2
    status=1
  fi
done
exit "$status"
