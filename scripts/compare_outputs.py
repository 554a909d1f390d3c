#!/usr/bin/python3
"""Compares two biasreg output folders number by number, timing aside.

Every CSV cell and every summary.json value of DIR_A is compared with the one
at the same place in DIR_B. Numbers may differ by at most TOL relative (to the
larger magnitude of the two) or by at most ABS absolute (for values near
zero, such as mean errors); text, the set of files, the shape of the tables
and every other file's bytes must match exactly. Iteration means, converged fractions and other
counts are numbers like the rest, so a changed count shows as a large
relative difference. Prints the largest relative differences; exit status 0
when everything is within the tolerances, 1 otherwise, 2 on bad usage (a
folder that is not a run's output: no summary.json, or one that does not
parse).

Usage: compare_outputs.py DIR_A DIR_B [--tolerance TOL] [--abs-tolerance ABS]
                          [--show N] [--ignore KEY ...]
       (TOL default 1e-9, ABS default 0, N default 5; KEY a summary.json key,
       CSV column or file name left out besides the timing ones, summary.json's
       provenance and report.html, e.g. config, block_trials or vector_math)
"""
import argparse
import json
import math
import os
import sys

TIMING = {"seconds", "trials_per_second", "us_per_report"}
# What made a run (its build, date, host, threads) and the page drawn from its
# tables: not results, so left out like the timings.
PROVENANCE = {"provenance", "report.html"}


def as_number(text):
    try:
        return float(text)
    except ValueError:
        return None


class Comparison:
    def __init__(self, ignored=(), absolute=0.0):
        self.ignored = TIMING | PROVENANCE | set(ignored)
        self.absolute = absolute
        self.numbers = []   # (relative difference, place, a, b), beyond `absolute`
        self.mismatches = []  # (place, what)

    def value(self, a, b, place):
        x, y = as_number(str(a)), as_number(str(b))
        if x is None or y is None:
            if str(a) != str(b):
                self.mismatches.append((place, f"{a!r} against {b!r}"))
            return
        if x == y or (math.isnan(x) and math.isnan(y)):
            return
        if math.isinf(x) or math.isinf(y) or math.isnan(x) or math.isnan(y):
            self.numbers.append((math.inf, place, a, b))
            return
        if abs(x - y) <= self.absolute:
            return
        self.numbers.append((abs(x - y) / max(abs(x), abs(y)), place, a, b))

    def json(self, a, b, place):
        if isinstance(a, dict) and isinstance(b, dict):
            differing = (set(a) ^ set(b)) - self.ignored
            if differing:
                self.mismatches.append((place, f"keys {sorted(differing)}"))
            for key in a:
                if key in b and key not in self.ignored:
                    self.json(a[key], b[key], f"{place}.{key}")
        elif isinstance(a, list) and isinstance(b, list):
            if len(a) != len(b):
                self.mismatches.append((place, f"{len(a)} against {len(b)} values"))
            for i, (p, q) in enumerate(zip(a, b)):
                self.json(p, q, f"{place}[{i}]")
        elif isinstance(a, (dict, list)) or isinstance(b, (dict, list)):
            self.mismatches.append((place, "different kinds of value"))
        else:
            self.value(a, b, place)

    def csv(self, path_a, path_b, name):
        rows_a = open(path_a, encoding="utf-8").read().splitlines()
        rows_b = open(path_b, encoding="utf-8").read().splitlines()
        if len(rows_a) != len(rows_b):
            self.mismatches.append((name, f"{len(rows_a)} against {len(rows_b)} lines"))
        header = rows_a[0].split(",") if rows_a else []
        for line, (row_a, row_b) in enumerate(zip(rows_a, rows_b), start=1):
            cells_a, cells_b = row_a.split(","), row_b.split(",")
            if len(cells_a) != len(cells_b):
                self.mismatches.append((f"{name}:{line}", "different column counts"))
                continue
            for column, (p, q) in enumerate(zip(cells_a, cells_b)):
                label = header[column] if column < len(header) else str(column)
                if label in self.ignored:
                    continue
                self.value(p, q, f"{name}:{line}:{label}")


def files(root):
    found = set()
    for folder, _, names in os.walk(root):
        for name in names:
            found.add(os.path.relpath(os.path.join(folder, name), root))
    return found


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a")
    parser.add_argument("b")
    parser.add_argument("--tolerance", type=float, default=1e-9)
    parser.add_argument("--show", type=int, default=5)
    parser.add_argument("--abs-tolerance", type=float, default=0.0)
    parser.add_argument("--ignore", action="append", default=[])
    args = parser.parse_args()
    for folder in (args.a, args.b):
        if not os.path.isfile(os.path.join(folder, "summary.json")):
            print(f"compare_outputs: {folder}: not a biasreg output folder (no summary.json)",
                  file=sys.stderr)
            return 2
    comparison = Comparison(args.ignore, args.abs_tolerance)
    names_a, names_b = files(args.a), files(args.b)
    names_a = {n for n in names_a if os.path.basename(n) not in comparison.ignored}
    names_b = {n for n in names_b if os.path.basename(n) not in comparison.ignored}
    for name in sorted(names_a ^ names_b):
        comparison.mismatches.append((name, "in one folder only"))
    for name in sorted(names_a & names_b):
        path_a, path_b = os.path.join(args.a, name), os.path.join(args.b, name)
        if name.endswith(".csv"):
            comparison.csv(path_a, path_b, name)
        elif name.endswith(".json"):
            documents = []
            for path in (path_a, path_b):
                try:
                    with open(path, encoding="utf-8") as f:
                        documents.append(json.load(f))
                except (ValueError, UnicodeDecodeError) as error:
                    print(f"compare_outputs: {path}: not JSON ({error})", file=sys.stderr)
                    return 2
            comparison.json(documents[0], documents[1], name)
        else:
            with open(path_a, "rb") as fa, open(path_b, "rb") as fb:
                if fa.read() != fb.read():
                    comparison.mismatches.append((name, "different bytes"))
    comparison.numbers.sort(key=lambda item: item[0], reverse=True)
    worst = comparison.numbers[0][0] if comparison.numbers else 0.0
    print(f"{len(comparison.numbers)} numbers differ; largest relative difference {worst:.3g}"
          f" (tolerance {args.tolerance:g}, absolute {args.abs_tolerance:g})")
    for relative, place, a, b in comparison.numbers[: args.show]:
        print(f"  {relative:.3g}  {place}: {a} against {b}")
    for place, what in comparison.mismatches[: args.show]:
        print(f"  mismatch  {place}: {what}")
    ok = not comparison.mismatches and worst <= args.tolerance
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
