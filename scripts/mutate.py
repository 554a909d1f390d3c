#!/usr/bin/env python3
"""Mutation testing: each mutation of tests/mutations/mutations.toml applied
alone in a scratch worktree of HEAD, built (release preset), the suite run
(ctest, stopping at the first failure): first the tests its optional `tests`
regex names, then, when they pass, the whole suite.  A mutation is killed
when the build succeeds and a test fails, survives when every test passes,
and is invalid when it does not build or its text is not found exactly
once.  Prints each and the score; exit status 1 when a mutation survives or
is invalid.

usage: scripts/mutate.py [--only NAME ...] [--list] [--keep DIR] [--jobs N]

Each mutation costs an incremental build (its file and what links it) and a
ctest run: on the 2-core machine about 2-4 minutes for a killed one, about
5 minutes for a survivor (the whole suite), so the full list takes 30-60
minutes: it is not in .ci/run.
"""
import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run(command, cwd, log, timeout=None):
    with open(log, "a") as out:
        out.write(f"$ {' '.join(command)}\n")
        out.flush()
        try:
            return subprocess.run(command, cwd=cwd, stdout=out, stderr=subprocess.STDOUT,
                                  timeout=timeout).returncode
        except subprocess.TimeoutExpired:
            out.write("timed out\n")
            return 124


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", default=None, help="mutation names to run")
    parser.add_argument("--list", action="store_true", help="list the mutations and stop")
    parser.add_argument("--keep", help="the scratch worktree (kept; default: a temporary one)")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 2)
    args = parser.parse_args()
    with open(os.path.join(ROOT, "tests", "mutations", "mutations.toml"), "rb") as f:
        mutations = tomllib.load(f)["mutation"]
    if args.only:
        unknown = set(args.only) - {m["name"] for m in mutations}
        if unknown:
            sys.exit(f"mutate: no mutation {', '.join(sorted(unknown))}")
        mutations = [m for m in mutations if m["name"] in args.only]
    if args.list:
        for m in mutations:
            print(f"{m['name']:40s} {m['file']}: {m['breaks']}")
        return 0
    scratch = args.keep or tempfile.mkdtemp(prefix="biasreg-mutate-")
    log = os.path.join(scratch + ".log")
    if not os.path.isdir(os.path.join(scratch, ".git")) and not os.path.isfile(
            os.path.join(scratch, ".git")):
        shutil.rmtree(scratch, ignore_errors=True)
        subprocess.run(["git", "worktree", "add", "--detach", scratch, "HEAD"], cwd=ROOT,
                       check=True, capture_output=True)
    print(f"mutate: worktree {scratch}, log {log}")
    if run(["cmake", "--preset", "release"], scratch, log) != 0 or \
            run(["cmake", "--build", "--preset", "release", "-j", str(args.jobs)], scratch, log):
        sys.exit("mutate: the unmutated tree does not build (see the log)")
    results = []
    for m in mutations:
        path = os.path.join(scratch, m["file"])
        with open(path) as f:
            original = f.read()
        start = time.time()
        if original.count(m["find"]) != 1:
            results.append((m["name"], "invalid", "text found %d times" % original.count(m["find"])))
        else:
            with open(path, "w") as f:
                f.write(original.replace(m["find"], m["replace"]))
            try:
                if run(["cmake", "--build", "--preset", "release", "-j", str(args.jobs)], scratch,
                       log) != 0:
                    results.append((m["name"], "invalid", "does not build"))
                else:
                    ctest = ["ctest", "--test-dir", "build/release", "-j", str(args.jobs),
                             "--stop-on-failure", "--output-on-failure"]
                    # The tests named by `tests` first (a fast kill); when they
                    # pass, the whole suite decides.
                    status = 0
                    if m.get("tests"):
                        status = run(ctest + ["-R", m["tests"]], scratch, log, timeout=3600)
                    if status == 0:
                        status = run(ctest, scratch, log, timeout=3600)
                    results.append((m["name"], "killed" if status != 0 else "SURVIVED", ""))
            finally:
                with open(path, "w") as f:
                    f.write(original)
        name, verdict, why = results[-1]
        print(f"  {verdict:9s} {name} ({time.time() - start:.0f} s){': ' + why if why else ''}",
              flush=True)
    # The tree back as it was, built, for the next run with --keep.
    run(["cmake", "--build", "--preset", "release", "-j", str(args.jobs)], scratch, log)
    killed = sum(1 for r in results if r[1] == "killed")
    print(f"mutate: {killed} of {len(results)} killed ({100.0 * killed / max(len(results), 1):.0f} %)")
    if not args.keep:
        subprocess.run(["git", "worktree", "remove", "--force", scratch], cwd=ROOT,
                       capture_output=True)
    return 0 if killed == len(results) else 1


if __name__ == "__main__":
    sys.exit(main())
