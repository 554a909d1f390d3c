// Typesets the pages' math with KaTeX, offline: pymdownx.arithmatex (generic
// mode) leaves every formula as \( ... \) or \[ ... \] in an element of class
// "arithmatex", and KaTeX's auto-render (published by scripts/docs_hooks.py
// from Debian's libjs-katex) turns those into math.
(function () {
  "use strict";

  function typeset() {
    if (typeof renderMathInElement !== "function") {
      console.warn("biasreg: KaTeX's auto-render is missing; math stays as source");
      return;
    }
    var nodes = document.querySelectorAll(".arithmatex");
    for (var i = 0; i < nodes.length; i++) {
      renderMathInElement(nodes[i], {
        delimiters: [
          { left: "\\(", right: "\\)", display: false },
          { left: "\\[", right: "\\]", display: true }
        ],
        throwOnError: false
      });
    }
  }

  // mkdocs-material's document$ emits on the first load and after every
  // instant navigation; without it, the page is typeset once when loaded.
  if (typeof document$ !== "undefined" && typeof document$.subscribe === "function") {
    document$.subscribe(typeset);
  } else if (document.readyState === "loading") {
    document.addEventListener("DOMContentLoaded", typeset);
  } else {
    typeset();
  }
})();
