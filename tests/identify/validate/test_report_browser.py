"""``report.html`` in a real headless browser (Debian's chromium; ``.ci/run`` installs it): every
figure decodes, the page neither names nor fetches anything outside itself, and nothing on it is
wider than a 1280 px window, with every folded section opened. Without the browser, the page's
order: the verdict per log first, then the figures, then the parameters with the correlation
matrices folded away.

The page itself has no script. The test renders a copy with a probe appended that writes, once
the page has loaded, each <img>'s decoded size (and each <svg>'s box) into the DOM, which
``--dump-dom`` prints. Any fetch from outside would go to a proxy that does not exist, so an
external figure could not load.
"""

from __future__ import annotations

import dataclasses
import re
import shutil
import subprocess

import numpy as np
import pytest

from servopneu.identify.validate import render_html, validate_bundle
from servopneu.plant import Bundle
from servopneu.plant.fitrecord import FitRecord

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")

PROBE = """<script>
window.addEventListener("load", function () {
  document.querySelectorAll("details").forEach(function (d) { d.open = true; });
  var out = ["width " + document.documentElement.scrollWidth + " " + document.body.scrollWidth + " "
             + window.innerWidth];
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


def _valve_fit_record(n, seed):
    """A valve fit record of ``n`` parameters with a dense covariance (an identified map's 41 x 41)."""
    rng = np.random.default_rng(seed)
    names = [f"b{i // 10}_c{i % 10}" for i in range(n)]
    a = rng.normal(size=(n, n))
    cov = a @ a.T * 1e-8
    parameters = {name: {"value": float(v), "stderr": float(np.sqrt(cov[i, i])), "unit": "kg/s"}
                  for i, (name, v) in enumerate(zip(names, rng.uniform(1e-3, 1e-2, n)))}
    return FitRecord("least squares (test)", {}, parameters, {"parameters": names, "matrix": cov.tolist()},
                     {"points": 4000, "residual_rms": 1e-4, "residual_unit": "kg/s", "fit_percent": 99.0,
                      "aic": None, "bic": None}).to_dict()


@pytest.fixture(scope="module")
def page(sticky):
    """The paper's valve and friction on the sticky rig (two verdicts), the valve with a fit record of 41
    parameters whose correlation matrix is wider than any page."""
    logs = [p for p in sticky.paths("tracking") if "sine" in p.name]
    paper = Bundle.paper()
    valve = dataclasses.replace(paper.valve, fit=_valve_fit_record(41, 5))
    return render_html(validate_bundle(logs, paper.replace(rig=Bundle.load(sticky.truth_path).rig, valve=valve)))


def test_the_verdict_leads_and_the_listings_are_folded(page):
    verdict, figures, parameters = (page.index(h) for h in ("<h2>Verdict per log</h2>", "<h2>Figures</h2>",
                                                            "<h2>Parameters of the bundle</h2>"))
    assert verdict < page.index("<img") and verdict < figures < parameters
    assert page.count('<div class="verdict">') == 2
    head = page[verdict:figures]
    for name in ("tracking-paper-sine-comp", "tracking-paper-sine-nocomp"):
        assert f"<code>{name}</code>: <span" in head
    assert "tracking RMS ratio" in head and "50 ms open-loop fit" in head and "band" in head
    assert "valve parameter correlations (41 x 41)" in page
    for table in re.findall(r"<table>.*?</table>", page, re.S):
        if table.count("<tr>") > 20:      # every long listing sits in a folded section
            start = page.index(table)
            assert page.rfind("<details>", 0, start) > page.rfind("</details>", 0, start), table[:200]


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
           "--virtual-time-budget=10000", "--window-size=1280,900", "--dump-dom", probe_page.as_uri()]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    probe = re.search(r'<pre id="probe">(.*?)</pre>', result.stdout, re.S)
    assert probe, result.stdout[-2000:]
    lines = probe.group(1).strip().splitlines()
    _, document_width, body_width, window_width = lines[0].split()
    assert int(window_width) == 1280
    assert int(document_width) <= 1280 and int(body_width) <= 1280, lines[0]
    figures = [line.split() for line in lines[1:]]
    assert len(figures) == page.count("<img") + page.count("<svg")
    for kind, complete, size in figures:
        width, height = (int(v) for v in size.split("x"))
        assert complete == "1" and width > 100 and height > 100, (kind, complete, size)
