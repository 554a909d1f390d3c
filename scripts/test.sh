#!/usr/bin/env bash
# Installs what is missing, builds, and runs the whole test suite with ctest.
# Exit status: ctest's.  BIASREG_PRESET=sanitize runs the address+undefined build;
# BIASREG_WERROR=ON makes every compiler warning an error (as CI does).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck source=scripts/deps.sh
source "$root/scripts/deps.sh"
biasreg_install_deps build report

preset="${BIASREG_PRESET:-release}"
cmake --preset "$preset" -S "$root" -DBIASREG_WERROR="${BIASREG_WERROR:-OFF}" \
  --log-level=WARNING >/dev/null
cmake --build --preset "$preset" -j"$(nproc)" -- --no-print-directory -s
cd "$root/build/$preset"
ctest --output-on-failure -j"$(nproc)"
