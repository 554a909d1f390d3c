#!/usr/bin/env bash
# Runs clang-tidy (Debian clang-tidy 14) with the repository's .clang-tidy over
# the sources of model/, sim/, estimators/ and app/ (or the files given), with
# the release build's compile_commands.json.  Prints every finding once and a
# count per check; exit status 1 on any finding.
# Usage: scripts/tidy.sh [FILE.cpp ...]     BIASREG_TIDY_JOBS=N (default: the cores)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck source=scripts/deps.sh
source "$root/scripts/deps.sh"
biasreg_install_deps build tidy

cmake --preset release -S "$root" --log-level=WARNING >/dev/null  # compile_commands.json
files=("$@")
if [ ${#files[@]} -eq 0 ]; then
  mapfile -t files < <(cd "$root" && find model sim estimators app -name '*.cpp' | sort)
fi
log="$(mktemp)"
trap 'rm -f "$log"' EXIT
cd "$root"
status=0
printf '%s\n' "${files[@]}" |
  xargs -P "${BIASREG_TIDY_JOBS:-$(nproc)}" -I{} \
    clang-tidy -p build/release --quiet {} >"$log" 2>&1 || status=$?
# A header's finding appears once per file that includes it: count it once.
findings="$(grep -E '^[^ ].*:[0-9]+:[0-9]+: (warning|error): .*\[[^]]+\]$' "$log" | sort -u || true)"
if [ -z "$findings" ] && [ "$status" -ne 0 ]; then
  grep -v 'warnings\? generated' "$log" >&2 || true
  echo "biasreg: clang-tidy failed (status $status)" >&2
  exit 1
fi
if [ -z "$findings" ]; then
  echo "biasreg: clang-tidy: no finding in ${#files[@]} files"
  exit 0
fi
echo "$findings"
echo "biasreg: clang-tidy: $(echo "$findings" | wc -l) finding(s) in ${#files[@]} files, per check:"
echo "$findings" | sed -E 's/.*\[([^]]+)\]$/\1/' | sort | uniq -c | sort -rn
exit 1
