"""Measure a page's layout in headless Chromium: a copy of the page gets a small inline script
that writes the numbers it measures into the DOM, which ``--dump-dom`` returns. The page itself
stays script-free; only the test's copy carries the script."""

import json
import re
import subprocess

#: What the script measures, at the window's width: the document's scroll and client widths and
#: height, every table box whose content is wider than its box, the bottom edge of the element
#: ``#<first_id>``, the words inside collapsed <details> (their summaries left out), and the
#: height of the bracket of the first MathML matrix against the body's line height.
_SCRIPT = """
<script>
(function () {
  var out = {}, doc = document.documentElement;
  out.scrollWidth = doc.scrollWidth; out.clientWidth = doc.clientWidth;
  out.height = doc.scrollHeight;
  out.overflowing = [];
  document.querySelectorAll("table, .scroll").forEach(function (el) {
    if (el.scrollWidth > el.clientWidth + 1) {
      out.overflowing.push({tag: el.tagName, id: el.id, scrollWidth: el.scrollWidth,
                            clientWidth: el.clientWidth,
                            text: (el.textContent || "").slice(0, 80)});
    }
  });
  var first = document.getElementById(%(first_id)s);
  out.firstBottom = first ? first.getBoundingClientRect().bottom + window.scrollY : null;
  var words = 0;
  document.querySelectorAll("details").forEach(function (d) {
    if (d.parentElement.closest("details")) { return; }
    var text = d.textContent, s = d.querySelector("summary");
    if (s) { text = text.replace(s.textContent, ""); }
    words += (text.match(/\\S+/g) || []).length;
  });
  out.collapsedWords = words;
  out.lineHeight = parseFloat(getComputedStyle(document.body).lineHeight);
  out.bracket = null;
  var tables = document.querySelectorAll("math mtable");
  for (var i = 0; i < tables.length && out.bracket === null; i++) {
    var row = tables[i].parentElement, mos = row.querySelectorAll(":scope > mo");
    var rows = tables[i].querySelectorAll("mtr");
    if (rows.length === 2 && rows[0].querySelectorAll("mtd").length === 2 && mos.length) {
      out.bracket = mos[0].getBoundingClientRect().height;
      out.bracketText = mos[0].textContent;
    }
  }
  var pre = document.createElement("pre");
  pre.id = "measured"; pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
})();
</script>
"""


def measure(chromium, page, folder, width, height=900, first_id="what-holds"):
    """The layout numbers of ``page`` (a path) at ``width`` x ``height`` px (see _SCRIPT), from
    a copy with the measuring script written into ``folder``."""
    text = open(page, encoding="utf-8").read()
    copy = folder / f"measure-{width}.html"
    copy.write_text(text.replace("</body>", _SCRIPT % {"first_id": json.dumps(first_id)}
                                 + "</body>"), encoding="utf-8")
    proc = subprocess.run([chromium, "--headless=new", "--no-sandbox", "--disable-gpu",
                           "--hide-scrollbars", "--no-first-run", "--disable-sync",
                           "--disable-background-networking", "--disable-component-update",
                           f"--window-size={width},{height}", "--virtual-time-budget=10000",
                           "--dump-dom", f"file://{copy}"],
                          capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr[-2000:]
    found = re.search(r'<pre id="measured">(.*?)</pre>', proc.stdout, re.S)
    assert found, "the measuring script wrote nothing: " + proc.stderr[-2000:]
    return json.loads(found.group(1).replace("&quot;", '"').replace("&amp;", "&")
                      .replace("&lt;", "<").replace("&gt;", ">"))


def screenshot(chromium, page, path, width, height):
    """A PNG of ``page`` at ``width`` x ``height`` px written to ``path``."""
    proc = subprocess.run([chromium, "--headless=new", "--no-sandbox", "--disable-gpu",
                           "--hide-scrollbars", "--no-first-run", f"--window-size={width},{height}",
                           f"--screenshot={path}", f"file://{page}"],
                          capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0 and path.exists(), proc.stderr[-2000:]
    return path
