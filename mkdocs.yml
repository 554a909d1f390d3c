# biasreg's documentation site: ./scripts/docs.sh builds it into
# build/docs/site (open build/docs/site/index.html), offline.
site_name: biasreg
site_description: A Monte-Carlo harness for radar bias estimation
docs_dir: docs
site_dir: build/docs/site
# Pages link to each other as files (findings.md), so the site also reads
# from disk without a web server.
use_directory_urls: false
strict: true

theme:
  name: material
  font: false          # the system's fonts: nothing is fetched when a page is viewed
  features:
    - navigation.sections
    - navigation.top
    - toc.follow

nav:
  - Home: index.md
  - The project (README): repo/README.md
  - Findings: findings.md
  - Reference: reference.md
  - Performance: performance.md
  - Python and C++ package: python.md
  - The mathematics (DESIGN): DESIGN.md
  - API:
      - Python API: api/python.md
      - C++ API: api/cpp.md
  - Contributing: repo/CONTRIBUTING.md

hooks:
  - scripts/docs_hooks.py

markdown_extensions:
  - toc:
      permalink: true
      # GitHub's heading anchors, which the pages' links use.
      slugify: !!python/object/apply:pymdownx.slugs.slugify {kwds: {case: lower}}
  - tables
  - fenced_code
  - admonition
  - pymdownx.superfences
  - pymdownx.highlight:
      use_pygments: true
  # $...$ and $$...$$ (as GitHub reads them) left for KaTeX to typeset in the
  # browser: docs/javascripts/math.js, with KaTeX from Debian's libjs-katex
  # that scripts/docs_hooks.py publishes under assets/katex/ (nothing fetched).
  - pymdownx.arithmatex:
      generic: true

extra_css:
  - assets/katex/katex.min.css
extra_javascript:
  - assets/katex/katex.min.js
  - assets/katex/contrib/auto-render.js
  - javascripts/math.js

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          # A copy of python/biasreg.pyi as biasreg.py (scripts/docs_hooks.py):
          # read by static analysis, the extension module is not imported.
          paths: [build/docs/python-api]
          options:
            docstring_style: numpy
            show_if_no_docstring: true
            show_source: false
            show_root_heading: false
            show_root_toc_entry: false
            members_order: source
            show_signature_annotations: true
            separate_signature: true
            heading_level: 2
