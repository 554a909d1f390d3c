"""Exits non-zero unless two biasreg output folders are the same, byte for byte,
except for timing and how the run was made: summary.json is compared without
its timing fields and without its provenance's threads, processes, date and
host; report.html without its table of those facts; sweep.csv without its
seconds column.

Usage: same_outputs.py DIR_A DIR_B
"""
import json
import os
import re
import sys

TIMING = {"seconds", "trials_per_second", "us_per_report"}


def without_timing(node):
    if isinstance(node, dict):
        return {k: without_timing(v) for k, v in node.items() if k not in TIMING}
    if isinstance(node, list):
        return [without_timing(v) for v in node]
    return node


MADE = {"threads", "processes", "date", "host"}


def without_making(summary):
    summary = without_timing(summary)
    for key in MADE:
        summary.get("provenance", {}).pop(key, None)
    return summary


def report_body(path):
    text = open(path, encoding="utf-8").read()
    return re.sub(r'<table class="facts">.*?</table>', "", text, count=1, flags=re.S)


def sweep_rows(path):
    lines = open(path, encoding="utf-8").read().splitlines()
    header = lines[0].split(",")
    keep = [i for i, name in enumerate(header) if name != "seconds"]
    return [[row.split(",")[i] for i in keep] for row in lines]


def files(root):
    out = set()
    for folder, _, names in os.walk(root):
        for name in names:
            out.add(os.path.relpath(os.path.join(folder, name), root))
    return out


def main(a, b):
    fa, fb = files(a), files(b)
    if fa != fb:
        sys.exit(f"different files: only in {a}: {sorted(fa - fb)}; only in {b}: {sorted(fb - fa)}")
    if not fa:
        sys.exit(f"{a} is empty")
    for name in sorted(fa):
        pa, pb = os.path.join(a, name), os.path.join(b, name)
        if os.path.basename(name) == "summary.json":
            same = without_making(json.load(open(pa))) == without_making(json.load(open(pb)))
        elif os.path.basename(name) == "report.html":
            same = report_body(pa) == report_body(pb)
        elif os.path.basename(name) == "sweep.csv":
            same = sweep_rows(pa) == sweep_rows(pb)
        else:
            same = open(pa, "rb").read() == open(pb, "rb").read()
        if not same:
            sys.exit(f"{name} differs between {a} and {b}")
    print(f"{len(fa)} files the same in {a} and {b}")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
