#!/bin/sh
# CONTRIBUTING's recipe for an estimator, followed on a copy of the sources:
# a file pair in estimators/ and a test in tests/estimators/, nothing else
# edited.  The configuration must then list the estimator in the registry
# and the test in the suite, and the new files must compile.
# Usage: recipe_test.sh SOURCE_DIR CXX EIGEN_INCLUDE_DIR
set -eu
source_dir=$1 cxx=$2 eigen=$3
here=$source_dir/tests/estimators/recipe
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# The sources as they are, without any build folder.
(cd "$source_dir" && tar --exclude=./build --exclude=./.git -cf - .) | (cd "$work" && tar -xf -)
cp "$here/toy_estimator.hpp" "$here/toy_estimator.cpp" "$work/estimators/"
cp "$here/toy_estimator_test.cpp.txt" "$work/tests/estimators/toy_estimator_test.cpp"
cmake -S "$work" -B "$work/build" -DCMAKE_BUILD_TYPE=Release -DBIASREG_BUILD_BENCH=OFF \
      -DBIASREG_BUILD_PYTHON=OFF --log-level=WARNING >"$work/configure.log" 2>&1 || {
  cat "$work/configure.log"
  echo "FAIL: the configuration refused the added estimator"
  exit 1
}
list=$work/build/estimators/generated/estimators/estimator_list.inc
if ! grep -q kToyMeanEstimator "$list"; then
  echo "FAIL: the registry's generated list lacks the added estimator:"
  cat "$list"
  exit 1
fi
if ! grep -rq "toy_estimator_test.cpp" "$work/build/tests"; then
  echo "FAIL: the suite does not build the added test"
  exit 1
fi
for file in "$work/estimators/toy_estimator.cpp" "$work/tests/estimators/toy_estimator_test.cpp"; do
  "$cxx" -std=c++20 -fsyntax-only -I"$work" -I"$eigen" -I/usr/include "$file" || {
    echo "FAIL: $file does not compile"
    exit 1
  }
done
echo "ok: the estimator is registered and its test is in the suite, three files added"
