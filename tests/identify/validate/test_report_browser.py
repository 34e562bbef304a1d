"""``report.html`` in a real headless browser (Debian's chromium; ``.ci/run`` installs it): every
figure decodes, and the page neither names nor fetches anything outside itself.

The page itself has no script. The test renders a copy with a probe appended that writes, once
the page has loaded, each <img>'s decoded size (and each <svg>'s box) into the DOM, which
``--dump-dom`` prints. Any fetch from outside would go to a proxy that does not exist, so an
external figure could not load.
"""

from __future__ import annotations

import re
import shutil
import subprocess

import pytest

from servopneu.identify.validate import render_html, validate_bundle
from servopneu.plant import Bundle

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")

PROBE = """<script>
window.addEventListener("load", function () {
  var out = [];
  document.querySelectorAll("img").forEach(function (img) {
    out.push("img " + (img.complete ? 1 : 0) + " " + img.naturalWidth + "x" + img.naturalHeight);
  });
  document.querySelectorAll("svg").forEach(function (svg) {
    var box = svg.getBoundingClientRect(); out.push("svg 1 " + Math.round(box.width) + "x" + Math.round(box.height));
  });
  var pre = document.createElement("pre"); pre.id = "probe"; pre.textContent = out.join("\\n");
  document.body.appendChild(pre);
});
</script>"""


@pytest.fixture(scope="module")
def page(sticky):
    logs = [p for p in sticky.paths("tracking") if "sine" in p.name]
    return render_html(validate_bundle(logs, Bundle.paper().replace(rig=Bundle.load(sticky.truth_path).rig)))


def test_report_has_no_external_reference(page):
    assert not re.search(r"(?i)\b(https?:|ftp:)?//[a-z0-9.-]+\.[a-z]{2,}", page.replace("<!DOCTYPE html>", ""))
    assert not re.search(r"(?i)<(script|link|iframe|object|embed)\b", page)
    assert not re.search(r'(?i)\bsrc="(?!data:image/png;base64,)', page)
    assert page.count("<img") == 3 + 4 * 2   # friction, valve, benefit; four per log


@pytest.mark.skipif(CHROMIUM is None, reason="chromium not installed (apt-get install chromium; .ci/run does it)")
def test_every_figure_loads_in_headless_chromium(page, tmp_path):
    probe_page = tmp_path / "report-probe.html"
    probe_page.write_text(page.replace("</body>", PROBE + "</body>"))
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
           "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-extensions",
           f"--user-data-dir={tmp_path / 'profile'}", "--proxy-server=127.0.0.1:9", "--proxy-bypass-list=<-loopback>",
           "--virtual-time-budget=10000", "--window-size=1200,900", "--dump-dom", probe_page.as_uri()]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    probe = re.search(r'<pre id="probe">(.*?)</pre>', result.stdout, re.S)
    assert probe, result.stdout[-2000:]
    figures = [line.split() for line in probe.group(1).strip().splitlines()]
    assert len(figures) == page.count("<img") + page.count("<svg")
    for kind, complete, size in figures:
        width, height = (int(v) for v in size.split("x"))
        assert complete == "1" and width > 100 and height > 100, (kind, complete, size)
