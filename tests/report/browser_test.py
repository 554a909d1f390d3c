#!/usr/bin/python3
"""report.html in a real browser: headless Chromium opens the report of a
small run of each form, logs no console message, and its screenshot is not
blank (a share of the page is ink, in more than one colour).  A planted
console error first proves the check sees such messages.  Exits 77 (ctest's
skip) with the reason when Chromium is not installed.

Usage: browser_test.py BIASREG SOURCE_DIR WORK_DIR
"""
import os
import shutil
import subprocess
import sys

import matplotlib.image
import numpy as np


def chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def render(browser, page, shot):
    """The console lines Chromium logged for `page`, with a screenshot."""
    result = subprocess.run(
        [browser, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
         "--enable-logging=stderr", "--v=0", "--window-size=1360,1800",
         f"--screenshot={shot}", f"file://{os.path.abspath(page)}"],
        capture_output=True, text=True, timeout=120, check=False)
    if not os.path.isfile(shot):
        sys.exit(f"FAIL: Chromium wrote no screenshot of {page} (exit {result.returncode}):\n"
                 f"{result.stderr[-2000:]}")
    return [line for line in result.stderr.splitlines() if ":CONSOLE" in line]


def ink(shot):
    """The share of pixels that are not white, and how many colours they have."""
    pixels = matplotlib.image.imread(shot)[:, :, :3]
    inked = np.any(pixels < 0.9, axis=2)
    colours = {tuple(c) for c in np.round(pixels[inked][::97] * 8).astype(int)}
    return inked.mean(), len(colours)


def main(exe, source, work):
    browser = chromium()
    if browser is None:
        print("skipped: no Chromium (apt-get install chromium; scripts/test.sh installs it)")
        return 77
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    planted = os.path.join(work, "planted.html")
    with open(planted, "w", encoding="utf-8") as f:
        f.write('<!DOCTYPE html><html><body><p>planted</p>'
                '<script>console.error("a planted error")</script></body></html>')
    if not any("a planted error" in line for line in render(browser, planted, planted + ".png")):
        sys.exit("FAIL: the planted console error was not seen: the check is blind")
    for config in ("quick.toml", "atc.toml"):
        out = os.path.join(work, config.replace(".toml", ""))
        subprocess.run([exe, "run", os.path.join(source, "configs", config), "--trials", "10",
                        "--out", out], check=True, capture_output=True)
        shot = out + ".png"
        console = render(browser, os.path.join(out, "report.html"), shot)
        if console:
            sys.exit(f"FAIL: {config}'s report logged:\n" + "\n".join(console))
        share, colours = ink(shot)
        print(f"{config}: {share:.1%} of the screenshot inked, {colours} colours")
        # The top 1800 px hold the facts, the table and the first charts.
        if share < 0.03 or colours < 4:
            sys.exit(f"FAIL: {config}'s report looks blank ({share:.2%} inked, "
                     f"{colours} colours)")
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:4]))
