#!/usr/bin/env bash
# Builds the documentation site into build/docs/site (open
# build/docs/site/index.html): Doxygen's C++ reference from the headers' ///
# comments into build/docs/cpp, then MkDocs over docs/ (mkdocs.yml,
# scripts/docs_hooks.py), which publishes that reference under cpp/ and the
# Python API from python/biasreg.pyi, and KaTeX (libjs-katex) under
# assets/katex/ to typeset the pages' math.  Offline: only Debian packages,
# installed when missing; nothing is fetched at build time or when a page is
# viewed.  Any warning fails: Doxygen's (docs/Doxyfile), a link or an
# anchor that does not resolve, in the site or in README.md and
# CONTRIBUTING.md (mkdocs build --strict checks those too).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck source=scripts/deps.sh
source "$root/scripts/deps.sh"
biasreg_install_deps docs
cd "$root"
out=build/docs
mkdir -p "$out"

# Doxygen into a fresh folder, so that no page of a removed header stays.
rm -rf "$out/cpp.new"
if ! (cat docs/Doxyfile; echo "HTML_OUTPUT = cpp.new") | doxygen - >"$out/doxygen.log" 2>&1; then
  cat "$out/doxygen.log" >&2
  echo "biasreg: Doxygen failed or warned (docs/Doxyfile; log: $out/doxygen.log)" >&2
  exit 1
fi
if [ -s "$out/doxygen.log" ]; then
  cat "$out/doxygen.log" >&2
  echo "biasreg: Doxygen printed warnings (docs/Doxyfile)" >&2
  exit 1
fi
rm -rf "$out/cpp"
mv "$out/cpp.new" "$out/cpp"

# MkDocs writes build/docs/site anew (--strict: any warning fails the build);
# its log is printed without the INFO lines, and only when it fails.
if ! /usr/bin/python3 -m mkdocs build --strict --config-file mkdocs.yml >"$out/mkdocs.log" 2>&1; then
  grep -v -e '^INFO' -e '^  ' "$out/mkdocs.log" >&2 || true
  echo "biasreg: mkdocs build --strict failed (log: $out/mkdocs.log)" >&2
  exit 1
fi
echo "biasreg: the site is in $out/site (open $out/site/index.html)"
