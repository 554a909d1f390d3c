#!/bin/sh
# A form left out is a compile error: the snippet with every form compiles,
# the same snippet without `recursive` does not, and fails for that reason.
# Usage: forms_compile_test.sh CXX SOURCE_DIR EIGEN_INCLUDE_DIR
set -u
cxx=$1 source=$2 eigen=$3
snippet=$source/tests/estimators/forms/forgotten_form.cpp
compile() {
  "$cxx" -std=c++20 -fsyntax-only -I"$source" -I"$eigen" "$@" "$snippet"
}
if ! compile -DBIASREG_WRITE_RECURSIVE; then
  echo "FAIL: the snippet with both forms does not compile"
  exit 1
fi
if errors=$(compile 2>&1); then
  echo "FAIL: an estimator without its recursive form compiled"
  exit 1
fi
if ! printf '%s\n' "$errors" | grep -q "abstract"; then
  echo "FAIL: the snippet failed, but not for its missing form:"
  printf '%s\n' "$errors"
  exit 1
fi
echo "ok: a forgotten form stops the build"
