#!/usr/bin/env python3
"""Markdown table of a `biasreg run`: final RMSE, sqrt(CRLB), efficiency
(RMSE / sqrt(CRLB)), NEES and time per trial, per target and estimator.

usage: results_table.py RESULTS_DIR
"""
import json
import math
import os
import sys


def fmt(x, spec):
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def main(argv):
    if len(argv) != 1:
        print(__doc__, file=sys.stderr)
        return 2
    path = os.path.join(argv[0], "summary.json")
    if not os.path.exists(path):
        print(f"results_table: {path}: not found", file=sys.stderr)
        return 2
    summary = json.load(open(path))
    print("| target | estimator | RMSE range (m) | sqrt(CRLB) range (m) | efficiency range "
          "| RMSE bearing (mrad) | sqrt(CRLB) bearing (mrad) | efficiency bearing | NEES | us/trial |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for s in summary["scenarios"]:
        for name, e in s["estimators"].items():
            rmse, crlb = e["final_rmse"], e["final_crlb_sqrt"]
            per_trial_us = 1e6 * e["seconds"] / s["trials"]
            print(f"| {s['name']} | {name} | {fmt(rmse[0], '.3f')} | {fmt(crlb[0], '.3f')} "
                  f"| {fmt(rmse[0] / crlb[0], '.3f')} | {fmt(1e3 * rmse[1], '.4f')} "
                  f"| {fmt(1e3 * crlb[1], '.4f')} | {fmt(rmse[1] / crlb[1], '.3f')} "
                  f"| {fmt(e.get('final_nees'), '.2f')} | {fmt(per_trial_us, '.1f')} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
