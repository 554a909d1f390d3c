#!/usr/bin/env bash
# The installed package from outside the repository: install BUILD_DIR into a
# fresh prefix, configure and build examples/cpp_consumer against it with
# find_package(biasreg CONFIG REQUIRED), run it on the public sample and check
# it agrees with `biasreg estimate` to the last digit.
# Usage: consumer_test.sh BUILD_DIR SOURCE_DIR
set -euo pipefail
build="$1" source="$2"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cmake --install "$build" --prefix "$work/prefix" >/dev/null
cmake -S "$source/examples/cpp_consumer" -B "$work/consumer" -DCMAKE_PREFIX_PATH="$work/prefix" \
      -DCMAKE_BUILD_TYPE=Release --log-level=WARNING >/dev/null
cmake --build "$work/consumer" -- --no-print-directory -s >/dev/null
data="$source/tests/data/sample_paper_cv.csv"
"$work/consumer/wnls_from_csv" "$data" > "$work/consumer.txt"
"$work/prefix/bin/biasreg" estimate --input "$data" --estimator wnls > "$work/command.json"
/usr/bin/python3 - "$work/consumer.txt" "$work/command.json" <<'PY'
import json, sys
mine = dict(line.split() for line in open(sys.argv[1]))
command = json.load(open(sys.argv[2]))
for key in ("range_bias_m", "bearing_bias_rad"):
    a, b = float(mine[key]), float(command[key])
    if a != b:
        sys.exit(f"{key}: consumer {a!r} != command {b!r}")
print("consumer agrees with the command:", mine["range_bias_m"], mine["bearing_bias_rad"])
PY
