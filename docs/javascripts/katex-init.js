// Typeset the equations that pymdownx.arithmatex (generic mode) left in the page:
// <span class="arithmatex">\(...\)</span> inline, <div class="arithmatex">\[...\]</div> displayed.
// KaTeX itself is bundled into the site (assets/katex, docs/hooks/katex.py), never fetched.
// A formula KaTeX cannot parse is reported on the console, which the site test treats as a failure.
(function () {
  function typeset(root) {
    root.querySelectorAll(".arithmatex").forEach(function (el) {
      if (el.dataset.typeset || el.dataset.failed) return;
      var tex = el.textContent.trim();
      var display = tex.startsWith("\\[");
      tex = tex.replace(/^\\[\(\[]/, "").replace(/\\[\)\]]$/, "");
      try {
        katex.render(tex, el, { displayMode: display, fleqn: true, throwOnError: true, strict: "error" });
        el.dataset.typeset = "1";
      } catch (err) {
        el.dataset.failed = "1";
        console.error("KaTeX could not typeset " + JSON.stringify(tex) + ": " + err.message);
      }
    });
  }
  if (typeof document$ !== "undefined") {
    document$.subscribe(function () { typeset(document.body); });
  } else {
    document.addEventListener("DOMContentLoaded", function () { typeset(document.body); });
  }
})();
