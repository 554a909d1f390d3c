#!/usr/bin/env python3
"""Every relative link and image of README.md, CONTRIBUTING.md and docs/*.md
resolves to a file of the repository (anchors aside), and the README stays a
page a newcomer reads (at most 250 lines).  Usage: doc_links_test.py ROOT"""
import glob
import os
import re
import sys

root = sys.argv[1]
pages = [os.path.join(root, p) for p in ("README.md", "CONTRIBUTING.md")]
pages += sorted(glob.glob(os.path.join(root, "docs", "*.md")))
broken = []
links = 0
for page in pages:
    with open(page, encoding="utf-8") as f:
        text = f.read()
    # Code spans and blocks hold no links.
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    text = re.sub(r"`[^`\n]*`", "", text)
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"^(https?:|mailto:|#)", target):
            continue
        links += 1
        path = os.path.normpath(os.path.join(os.path.dirname(page), target.split("#")[0]))
        if not os.path.exists(path):
            broken.append(f"{os.path.relpath(page, root)}: {target}")
with open(os.path.join(root, "README.md"), encoding="utf-8") as f:
    readme_lines = sum(1 for _ in f)
if broken:
    print("broken links:\n  " + "\n  ".join(broken))
if readme_lines > 250:
    print(f"README.md has {readme_lines} lines (at most 250)")
if links == 0:
    print("no link found: the checker is broken")
sys.exit(1 if broken or readme_lines > 250 or links == 0 else 0)
