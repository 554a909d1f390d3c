#!/usr/bin/env bash
# `pip install` of a clean copy of the sources into a fresh virtual
# environment, offline (--no-index, --no-build-isolation: Debian's setuptools
# and numpy through --system-site-packages); then, outside the tree, the
# module from the environment: its version, its stub and a tiny run().  Also
# that `cmake --install` of BUILD_DIR puts the module where its prefix's
# Python looks.  Exit 77 (skipped) without python3-venv or setuptools.
# Usage: pip_install_test.sh SOURCE_DIR BUILD_DIR WORK_DIR
set -euo pipefail
source="$1" build="$2" work="$3"
python=/usr/bin/python3
if ! "$python" -c 'import ensurepip, venv, setuptools, wheel' 2>/dev/null; then
  echo "skipped: needs python3-venv, python3-setuptools and python3-wheel" >&2
  exit 77
fi

# cmake --install's directory for the configured prefix is on sys.path.
prefix="$(sed -n 's/^CMAKE_INSTALL_PREFIX:PATH=//p' "$build/CMakeCache.txt")"
dir="$(sed -n 's/^BIASREG_PYTHON_INSTALL_DIR:STRING=//p' "$build/CMakeCache.txt")"
"$python" -c 'import sys; d = sys.argv[1]; sys.exit(0 if d in sys.path else f"{d} is not on sys.path")' \
  "$prefix/$dir"

rm -rf "$work"
mkdir -p "$work/src" "$work/elsewhere"
# The clean copy: the files git knows (and new ones it does not ignore), no build folders.
git -C "$source" ls-files -z --cached --others --exclude-standard |
  (cd "$source" && tar --null --ignore-failed-read -T - -cf - 2>/dev/null) | tar -C "$work/src" -xf -
"$python" -m venv --system-site-packages "$work/venv"
start=$(date +%s)
if ! "$work/venv/bin/python" -m pip install --no-index --no-build-isolation -q "$work/src" \
     >"$work/pip.log" 2>&1; then
  tail -40 "$work/pip.log" >&2
  exit 1
fi
echo "pip install: $(($(date +%s) - start)) s"

version="$(sed -n 's/^project(biasreg VERSION \([0-9.]*\).*/\1/p' "$source/CMakeLists.txt")"
cd "$work/elsewhere"
"$work/venv/bin/python" - "$work/venv" "$version" "$source/configs/quick.toml" <<'PY'
import os, sys
import biasreg
venv, version, config = sys.argv[1:]
assert biasreg.__file__.startswith(os.path.realpath(venv)) or biasreg.__file__.startswith(venv), \
    biasreg.__file__
assert biasreg.__version__ == version, (biasreg.__version__, version)
# A copy of the sources is no checkout of its own: its build says so, and
# takes no commit of a checkout it may sit in.
assert biasreg.__build__ == f"{version} (not built from a git checkout)", biasreg.__build__
assert os.path.exists(os.path.join(os.path.dirname(biasreg.__file__), "biasreg.pyi"))
out = biasreg.run(open(config).read(), trials=3, threads=1)
rmse = out["scenarios"][0]["estimators"]["wnls"]["rmse"]
assert rmse.shape == (50, 2) and (rmse > 0).all(), rmse
print("installed", biasreg.__version__, "at", biasreg.__file__)
PY
