"""MkDocs hooks of biasreg's documentation site (mkdocs.yml names this file).

The pages in docs/ are written to be read in the repository as well, so they
link to files outside docs/ (../README.md, ../plots/figures/*.png) and use
GitHub's heading anchors.  These hooks make the same links work in the site:

- README.md, CONTRIBUTING.md and the committed figures are published under
  repo/ (README as a page of its own), and every relative link of every page
  is rewritten from its place in the repository to its place in the site, so
  that MkDocs checks it (a link to a file that is published nowhere is a
  warning, and `mkdocs build --strict` fails);
- the Doxygen HTML in build/docs/cpp is published under cpp/;
- KaTeX, from Debian's libjs-katex (/usr/share/javascript/katex), is
  published under assets/katex/ (its script, its auto-render, its style sheet
  and its fonts), so that the math of the pages is typeset with nothing
  fetched (mkdocs.yml loads it, docs/javascripts/math.js runs it);
- the Python stub python/biasreg.pyi is copied to build/docs/python-api/
  as biasreg.py, where mkdocstrings' static analysis finds it;
- after the build, every link with an #anchor to a page of the site is
  checked against the ids of that page (MkDocs itself checks files only).
"""
import logging
import os
import posixpath
import re
import shutil
import subprocess
from html.parser import HTMLParser
from urllib.parse import unquote, urlsplit

from mkdocs.structure.files import File

log = logging.getLogger("mkdocs.plugins.biasreg")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOCS = os.path.join(ROOT, "docs")
BUILD = os.path.join(ROOT, "build", "docs")
CPP_HTML = os.path.join(BUILD, "cpp")
KATEX = "/usr/share/javascript/katex"
# KaTeX's files the site needs (its style sheet loads fonts/ relative to it).
KATEX_FILES = ["katex.min.js", "katex.min.css", "contrib/auto-render.js"]

# Files of the repository, outside docs/, that the site publishes under repo/.
REPO_PAGES = ["README.md", "CONTRIBUTING.md"]
REPO_FILE_FOLDERS = ["plots/figures"]
# Files in docs/ that are not part of the site.
NOT_PUBLISHED = {"Doxyfile", "doxygen_mainpage.md"}

# A Markdown link or image target: ](target) or ](target "title").
LINK = re.compile(r"(\]\()([^)\s]+)((?:\s+\"[^\"]*\")?\))")
FENCE = re.compile(r"^(```|~~~)")

_ids = {}      # page url -> ids in its HTML
_anchored = []  # (page url, page src, href) of links with a fragment


def _repo_file(path, src_dir, config):
    """A File whose site path is `path` and whose source is ROOT/src_dir/..."""
    f = File(path, config["docs_dir"], config["site_dir"], config["use_directory_urls"])
    f.abs_src_path = os.path.normpath(os.path.join(ROOT, src_dir, os.path.relpath(path, "repo")))
    return f


def _tracked(folder):
    """The files git tracks under folder (all files there if git has none)."""
    try:
        out = subprocess.run(["git", "-C", ROOT, "ls-files", "--", folder],
                             check=True, capture_output=True, text=True).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        out = []
    if not out:
        base = os.path.join(ROOT, folder)
        for dirpath, _, names in os.walk(base):
            out += [os.path.relpath(os.path.join(dirpath, n), ROOT) for n in names]
    return sorted(out)


def on_config(config):
    stub_dir = os.path.join(BUILD, "python-api")
    os.makedirs(stub_dir, exist_ok=True)
    source = os.path.join(ROOT, "python", "biasreg.pyi")
    target = os.path.join(stub_dir, "biasreg.py")
    with open(source, encoding="utf-8") as f:
        text = f.read()
    if not os.path.exists(target) or open(target, encoding="utf-8").read() != text:
        with open(target, "w", encoding="utf-8") as f:
            f.write(text)
    _ids.clear()
    _anchored.clear()
    return config


def on_files(files, config):
    for f in list(files):
        if f.src_uri in NOT_PUBLISHED:
            files.remove(f)
    for name in REPO_PAGES:
        files.append(_repo_file(posixpath.join("repo", name), "", config))
    for folder in REPO_FILE_FOLDERS:
        for rel in _tracked(folder):
            files.append(_repo_file(posixpath.join("repo", rel), "", config))
    _add_katex(files, config)
    if not os.path.isfile(os.path.join(CPP_HTML, "index.html")):
        log.warning("no Doxygen HTML in %s: run ./scripts/docs.sh", CPP_HTML)
    else:
        for dirpath, _, names in os.walk(CPP_HTML):
            for name in sorted(names):
                rel = os.path.relpath(os.path.join(dirpath, name), BUILD)
                files.append(File(rel.replace(os.sep, "/"), BUILD, config["site_dir"],
                                  config["use_directory_urls"]))
    return files


def _add_katex(files, config):
    fonts = os.path.join(KATEX, "fonts")
    if not all(os.path.isfile(os.path.join(KATEX, n)) for n in KATEX_FILES) \
            or not os.path.isdir(fonts):
        log.warning("no KaTeX in %s: apt-get install libjs-katex (./scripts/docs.sh does)", KATEX)
        return
    names = KATEX_FILES + ["fonts/" + n for n in sorted(os.listdir(fonts))
                           if os.path.isfile(os.path.join(fonts, n))]
    for name in names:
        f = File(posixpath.join("assets", "katex", name), config["docs_dir"],
                 config["site_dir"], config["use_directory_urls"])
        f.abs_src_path = os.path.join(KATEX, name)
        files.append(f)


def _source_dir(page):
    """The folder of the page's source, relative to the repository root."""
    rel = os.path.relpath(page.file.abs_src_path, ROOT)
    return posixpath.dirname(rel.replace(os.sep, "/"))


def _site_target(target, page):
    scheme, netloc, path, query, fragment = urlsplit(target)
    if scheme or netloc or not path or target.startswith("/"):
        return target
    in_repo = posixpath.normpath(posixpath.join(_source_dir(page), unquote(path)))
    if in_repo.startswith("docs/"):
        site_path = in_repo[len("docs/"):]
    elif in_repo.startswith(".."):
        return target  # outside the repository: MkDocs reports it
    else:
        site_path = posixpath.join("repo", in_repo)
    here = posixpath.dirname(page.file.src_uri)
    new = posixpath.relpath(site_path, here or ".")
    if fragment:
        new += "#" + fragment
    return new


def on_page_markdown(markdown, page, config, files):
    out, fenced = [], False
    for line in markdown.split("\n"):
        if FENCE.match(line.lstrip()):
            fenced = not fenced
        if not fenced:
            line = LINK.sub(lambda m: m.group(1) + _site_target(m.group(2), page) + m.group(3), line)
        out.append(line)
    return "\n".join(out)


class _Anchors(HTMLParser):
    def __init__(self):
        super().__init__()
        self.ids, self.hrefs = set(), []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if attrs.get("id"):
            self.ids.add(attrs["id"])
        if tag == "a" and attrs.get("name"):
            self.ids.add(attrs["name"])
        if tag == "a" and attrs.get("href") and "#" in attrs["href"]:
            self.hrefs.append(attrs["href"])


def _key(url):
    """A page's url as the key of _ids: 'findings/' and 'findings' alike."""
    return posixpath.normpath(url or ".")


def on_page_content(html, page, config, files):
    parser = _Anchors()
    parser.feed(html)
    _ids[_key(page.url)] = parser.ids
    for href in parser.hrefs:
        _anchored.append((page.url, page.file.src_uri, href))
    return html


def on_post_build(config):
    for url, src, href in _anchored:
        scheme, netloc, path, _, fragment = urlsplit(href)
        if scheme or netloc or not fragment:
            continue
        base = url if url.endswith("/") or not url else posixpath.dirname(url)
        target = _key(posixpath.join(base or ".", unquote(path))) if path else _key(url)
        if target not in _ids:
            continue  # not a Markdown page (Doxygen's, a figure): files are MkDocs' check
        if unquote(fragment) not in _ids[target]:
            log.warning("'%s' links to '%s', whose page has no anchor '#%s'", src, href, fragment)
