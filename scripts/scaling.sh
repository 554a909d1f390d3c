#!/usr/bin/env bash
# Strong and weak scaling of `biasreg run` over MPI processes and threads on
# this machine, and a model of the speed-up on a cluster from what it measures.
#
# Strong: configs/paper.toml at TRIALS trials (default 250000: over 10 s for one
# process and one thread here), K = 1, 2 processes x T = 1, 2 threads, whole
# process wall time; every run's outputs are checked byte-identical.
# Weak: TRIALS / 2 trials per process and thread.
# Model: the per-block compute time, the first process's merge time per block
# and the bytes per block (bench: block_merge_*), for 16, 64 and 256 processes.
#
# usage: ./scripts/scaling.sh [OUT] [TRIALS]     (OUT default: build/scaling)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck source=scripts/deps.sh
source "$root/scripts/deps.sh"
biasreg_install_deps build
out="${1:-$root/build/scaling}"
trials="${2:-250000}"

cmake --preset release -S "$root" --log-level=WARNING >/dev/null
cmake --build --preset release -j"$(nproc)" --target biasreg biasreg_benchmark biasreg_mpi \
  -- --no-print-directory -s
exe="$root/build/release/app/biasreg"
bench="$root/build/release/bench/biasreg_benchmark"
same="/usr/bin/python3 $root/tests/scale/same_outputs.py"
rm -rf "$out" && mkdir -p "$out"
cd "$out"

# Seconds of wall time of one whole run (mpirun included for K > 1).
timed() {  # processes threads trials config dir
  local start end
  start=$(date +%s.%N)
  if [ "$1" -eq 1 ]; then
    "$exe" run "$4" --trials "$3" --threads "$2" --out "$5"
  else
    mpirun --allow-run-as-root --oversubscribe -n "$1" \
      "$exe" run "$4" --trials "$3" --threads "$2" --out "$5"
  fi
  end=$(date +%s.%N)
  echo "$start $end" | awk '{printf "%.3f", $2 - $1}'
}

paper="$root/configs/paper.toml"
{
  echo "kind processes threads trials seconds"
  for pt in "1 1" "1 2" "2 1" "2 2"; do
    set -- $pt
    echo "strong $1 $2 $trials $(timed "$1" "$2" "$trials" "$paper" "strong.$1.$2")"
    [ "$pt" = "1 1" ] || $same strong.1.1 "strong.$1.$2" >/dev/null
  done
  half=$((trials / 2))
  for pt in "1 1" "2 1" "1 2"; do
    set -- $pt
    n=$((half * $1 * $2))
    echo "weak $1 $2 $n $(timed "$1" "$2" "$n" "$paper" "weak.$1.$2")"
  done
  # The general form's blocks: ATC, 64 trials (4 blocks of 16), one thread.
  echo "general 1 1 64 $(timed 1 1 64 "$root/configs/atc.toml" general)"
} > runs.txt

"$bench" --benchmark_filter='block_merge' --benchmark_format=json > merge.json 2>/dev/null

/usr/bin/python3 - "$out" <<'PY'
import json, math, os, sys

out = sys.argv[1]
runs = [line.split() for line in open(os.path.join(out, "runs.txt")).read().splitlines()[1:]]
runs = [(k, int(p), int(t), int(n), float(s)) for k, p, t, n, s in runs]
merge = {b["name"]: b for b in json.load(open(os.path.join(out, "merge.json")))["benchmarks"]}


def blocks(folder):
    summary = json.load(open(os.path.join(out, folder, "summary.json")))
    return sum(math.ceil(s["trials"] / s["block_trials"]) for s in summary["scenarios"])


print("## Measured on this machine (%d cores)\n" % os.cpu_count())
print("| run | processes | threads | trials | seconds | speed-up | efficiency |")
print("|---|---:|---:|---:|---:|---:|---:|")
base = {}
for kind, p, t, n, s in runs:
    if kind == "general":
        continue
    if (p, t) == (1, 1):
        base[kind] = s
    if kind == "strong":
        speedup = base[kind] / s
        print(f"| strong | {p} | {t} | {n} | {s:.2f} | {speedup:.2f} | {speedup / (p * t):.2f} |")
    else:
        efficiency = base[kind] / s
        print(f"| weak | {p} | {t} | {n} | {s:.2f} | | {efficiency:.2f} |")

# The model's inputs, from the runs above and the merge benchmark.
strong11 = next(s for k, p, t, n, s in runs if k == "strong" and (p, t) == (1, 1))
n_paper = blocks("strong.1.1")
c_paper = strong11 / n_paper
general = next(s for k, p, t, n, s in runs if k == "general")
n_general = blocks("general")
c_general = general / n_general
m_paper = merge["block_merge_paper"]
m_general = merge["block_merge_general"]
mu = {"paper": m_paper["real_time"] * 1e-9, "general": m_general["real_time"] * 1e-6}
size = {"paper": m_paper["bytes_per_block"], "general": m_general["bytes_per_block"]}
compute = {"paper": c_paper, "general": c_general}
total_blocks = {"paper": n_paper, "general": 3 * math.ceil(1e5 / 16)}  # ATC at 1e5 trials

print("\n## Model inputs\n")
print("| | compute per block | merge per block (first process) | bytes per block | blocks |")
print("|---|---:|---:|---:|---:|")
for k, label in (("paper", f"paper.toml, {runs[0][3]} trials"), ("general", "atc.toml, 1e5 trials")):
    print(f"| {label} | {compute[k] * 1e3:.3f} ms | {mu[k] * 1e6:.2f} us | {size[k] / 1e3:.1f} kB | "
          f"{total_blocks[k]} |")

print("\n## Modelled speed-up at K processes (one thread each)\n")
print("The first process computes its ceil(N/K) blocks and also receives and merges all N, in")
print("block order: T(K) = ceil(N/K) c + N s with s = mu + m / bw, so the speed-up is")
print("S(K) = N c / T(K), about K / (1 + K s / c): linear while K << K* = c / s, half of K at")
print("K*, and never more than N / ceil(N/K) (a process without a block is idle).\n")
print("| config | link into the first process | K* | S(16) | S(64) | S(256) |")
print("|---|---|---:|---:|---:|---:|")
for k in ("paper", "general"):
    for bw_name, bw in (("10 Gb/s Ethernet", 1.25e9), ("100 Gb/s InfiniBand", 12.5e9)):
        c, n = compute[k], total_blocks[k]
        s = mu[k] + size[k] / bw
        cells = [f"{n * c / (math.ceil(n / K) * c + n * s):.1f}" for K in (16, 64, 256)]
        print(f"| {k} | {bw_name} | {c / s:.0f} | " + " | ".join(cells) + " |")
PY
