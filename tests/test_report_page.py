"""The verify report in a real browser: headless Chromium renders ``report.html`` of the default scenario set at
1400 px and a script measures the page. Chromium is a test dependency (``make system-deps``, run by ``.ci/run``):
without it these tests fail, they never skip.

Measured: no horizontal page scroll, the whole matrix visible (no scroll inside it either), a reason on every
FAIL cell (checked against results.json), the page height as loaded (summary and matrix open, details
collapsed) under 15,000 px, and the filters working (severity ``should`` leaves exactly the should rows).
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from html import unescape
from pathlib import Path

import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
WIDTH_PX = 1400

MEASURE = """
<script>
window.addEventListener('load', () => {
  const doc = document.documentElement, wrap = document.querySelector('.matrix-wrap');
  const fails = [...document.querySelectorAll('table.matrix td[data-status="FAIL"]')].map(td => td.title);
  const loaded = {scrollWidth: doc.scrollWidth, clientWidth: doc.clientWidth, height: doc.scrollHeight,
    wrapScroll: wrap.scrollWidth, wrapClient: wrap.clientWidth, matrixRight: wrap.getBoundingClientRect().right,
    openScenarioDetails: document.querySelectorAll('#scenario-list details[open]').length, fails: fails};
  try {
    loaded.anchors = [...document.querySelectorAll('table.matrix td[data-status="FAIL"] a')].map(a => {
      const target = document.getElementById(decodeURIComponent(a.getAttribute('href').slice(1)));
      for (let p = target; p; p = p.parentElement) if (p.tagName === 'DETAILS') p.open = true;
      target.scrollIntoView();  // what the browser does for the link (scroll-margin-top applies)
      const bar = document.querySelector('.filters').getBoundingClientRect();
      return {href: a.getAttribute('href'), top: target ? target.getBoundingClientRect().top : null,
              barBottom: bar.bottom};
    });
  } catch (err) { loaded.anchors = String(err); }
  const gating = document.getElementById('f-gating'), pass = document.querySelector('input.f-status[value="PASS"]');
  gating.checked = true; pass.checked = false; gating.dispatchEvent(new Event('input', {bubbles: true}));
  const shown = sel => [...document.querySelectorAll(sel)].filter(e => !e.classList.contains('hidden') &&
                                                                       e.offsetParent !== null);
  loaded.gatingKeysRows = shown('#scenario-keys tr[data-scn] td:nth-child(2)').map(td => td.textContent);
  loaded.gatingSections = [...document.querySelectorAll('#scenario-list > details')]
    .filter(d => !d.classList.contains('hidden')).map(d => d.querySelector('summary span').id);
  gating.checked = false; pass.checked = true; gating.dispatchEvent(new Event('input', {bubbles: true}));
  const tag = document.getElementById('f-tag'); tag.value = 'sensing';
  tag.dispatchEvent(new Event('input', {bubbles: true}));
  loaded.sensing = [...document.querySelectorAll('#gating-table tr.filterable:not(.hidden)')]
    .map(r => ({req: r.dataset.req, n: +r.querySelector('span.n').textContent,
                keys: [...r.querySelectorAll('span.fs')].filter(s => !s.classList.contains('hidden'))
                  .map(s => s.querySelector('a').title), why: r.querySelector('td.worst-why').textContent}));
  loaded.sensingCount = +document.querySelector('#summary span.count').textContent;
  loaded.nongating = [document.querySelectorAll('#nongating-table tr.filterable:not(.hidden)').length,
                      +document.querySelector('span.count[data-of="#nongating-table"]').textContent];
  tag.value = ''; tag.dispatchEvent(new Event('input', {bubbles: true}));
  const sev = document.getElementById('f-sev'); sev.value = 'should';
  sev.dispatchEvent(new Event('input', {bubbles: true}));
  loaded.shouldRows = [...document.querySelectorAll('table.matrix tbody tr')]
    .filter(tr => !tr.classList.contains('hidden')).map(tr => tr.dataset.req);
  loaded.hashAfterSev = location.hash;
  const out = document.createElement('pre'); out.id = 'measured'; out.textContent = JSON.stringify(loaded);
  document.body.appendChild(out);
});
</script>
"""


def chromium(*args: str, profile: Path) -> subprocess.CompletedProcess:
    assert CHROMIUM is not None, "no Chromium installed: `make system-deps` (Debian's chromium, chromium-driver)"
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--no-first-run",
             "--disable-component-update", "--disable-sync", f"--user-data-dir={profile}"]  # fmt: skip
    return subprocess.run([CHROMIUM, *flags, *args], capture_output=True, text=True, timeout=120)


pytestmark = pytest.mark.xdist_group("default-verify")


@pytest.fixture(scope="module")
def report(default_verify: tuple[int, Path]) -> Path:
    """The session's one verify run of the default set (conftest.py)."""
    return default_verify[1]


@pytest.fixture(scope="module")
def measured(report: Path, tmp_path_factory: pytest.TempPathFactory) -> dict:
    page = report / "measure.html"
    page.write_text((report / "report.html").read_text().replace("</body>", MEASURE + "</body>"))
    profile = tmp_path_factory.mktemp("chromium-profile")
    proc = chromium(f"--window-size={WIDTH_PX},1000", "--virtual-time-budget=5000", "--dump-dom", page.as_uri(),
                    profile=profile)  # fmt: skip
    match = re.search(r"<pre id=\"measured\">(.*?)</pre>", proc.stdout, re.S)
    assert match, proc.stderr[-2000:]
    return json.loads(unescape(match.group(1)))


def test_matrix_is_fully_visible_at_1400_px(measured: dict) -> None:
    assert measured["scrollWidth"] <= measured["clientWidth"] <= WIDTH_PX, "no horizontal page scroll"
    assert measured["wrapScroll"] <= measured["wrapClient"], "no scroll inside the matrix: every column visible"
    assert measured["matrixRight"] <= WIDTH_PX


def test_every_fail_cell_carries_its_reason(measured: dict, report: Path) -> None:
    doc = json.loads((report / "results.json").read_text())
    failed = [(v["requirement_id"], s["id"], v["reason"]) for s in doc["scenarios"] for v in s["verdicts"]
              if s["cells"][v["requirement_id"]] == "FAIL"]  # fmt: skip
    assert len(measured["fails"]) == len(failed) == doc["summary"]["counts"]["cells"]["FAIL"] > 0
    titles = set(measured["fails"])
    for rid, sid, reason in failed:
        assert any(t.startswith(f"FAIL {rid} on {sid}: ") and reason in t for t in titles), (rid, sid)


def test_page_as_loaded_is_short_with_details_collapsed(measured: dict) -> None:
    assert measured["openScenarioDetails"] == 0
    assert measured["height"] < 15_000


def test_severity_filter_leaves_the_should_rows(measured: dict, report: Path) -> None:
    doc = json.loads((report / "results.json").read_text())
    should = [r["id"] for r in doc["requirements"] if r["severity"] == "should"]
    assert measured["shouldRows"] == should


def test_the_anchor_of_every_failing_cell_lands_below_the_sticky_bar(measured: dict) -> None:
    """Following a failing cell's link scrolls its row into view below the sticky filter bar, not under it."""
    anchors = measured["anchors"]
    assert len(anchors) == len(measured["fails"]) > 0
    under = [a["href"] for a in anchors if a["top"] < a["barBottom"] - 0.5]
    assert under == [], f"{len(under)} anchors land under the filter bar, e.g. {under[:3]}"


def test_gating_only_without_pass_leaves_only_the_scenarios_with_a_gating_failure(measured: dict, report: Path) -> None:
    """The scenario keys table and the scenario sections follow the filters as the matrix does (they once kept
    every scenario with "gating only" on and PASS off)."""
    doc = json.loads((report / "results.json").read_text())
    gating = {g["scenario_id"] for g in doc["summary"]["gating_failures"]}
    sections = {sid.removeprefix("scn-") for sid in measured["gatingSections"]}
    assert gating and sections == gating  # (the default set's ids are safe names already)
    assert set(measured["gatingKeysRows"]) == gating


def test_the_tag_filter_redoes_the_gating_table_over_the_scenarios_it_leaves(measured: dict, report: Path) -> None:
    """tag = sensing: each gating row lists only its sensing scenarios, its count and worst case follow, rows
    with none are hidden, and the heading's count says how many rows are left (they once kept every scenario)."""
    doc = json.loads((report / "results.json").read_text())
    tags = {s["id"]: s["tags"] for s in doc["scenarios"]}
    expected: dict[str, list[str]] = {}
    for g in doc["summary"]["gating_failures"]:
        if "sensing" in tags[g["scenario_id"]]:
            expected.setdefault(g["requirement_id"], []).append(g["scenario_id"])
    rows = {r["req"]: r for r in measured["sensing"]}
    assert set(rows) == set(expected) and measured["sensingCount"] == len(expected) > 0
    shown, counted = measured["nongating"]
    assert shown == counted  # the collapsed non-gating table's heading counts its rows left too
    for rid, row in rows.items():
        assert sorted(row["keys"]) == sorted(expected[rid]) and row["n"] == len(expected[rid]), rid
        assert row["why"].split(":")[0].strip("* ") in {doc_key(doc, sid) for sid in expected[rid]}, rid


def doc_key(doc: dict, scenario_id: str) -> str:
    return next(s["key"] for s in doc["scenarios"] if s["id"] == scenario_id)


SHARED = """
<script>
window.addEventListener('load', () => {
  const rows = [...document.querySelectorAll('table.matrix tbody tr')].filter(tr => !tr.classList.contains('hidden'));
  const out = document.createElement('pre'); out.id = 'measured';
  out.textContent = JSON.stringify({rows: rows.map(tr => tr.dataset.req), sev: document.getElementById('f-sev').value,
    pass: document.querySelector('input.f-status[value="PASS"]').checked});
  document.body.appendChild(out);
});
</script>
"""


def test_the_filter_state_is_in_the_fragment_so_a_filtered_view_is_a_link(measured: dict, report: Path,
                                                                          tmp_path: Path) -> None:  # fmt: skip
    """Changing a filter writes it into the URL fragment; opening the page with that fragment restores it."""
    assert measured["hashAfterSev"] == "#filter:sev=should"
    page = report / "shared.html"
    page.write_text((report / "report.html").read_text().replace("</body>", SHARED + "</body>"))
    proc = chromium(f"--window-size={WIDTH_PX},1000", "--virtual-time-budget=5000", "--dump-dom",
                    page.as_uri() + "#filter:sev=should&st=FAIL,ERR", profile=tmp_path / "profile")  # fmt: skip
    shared = json.loads(unescape(re.search(r"<pre id=\"measured\">(.*?)</pre>", proc.stdout, re.S).group(1)))
    doc = json.loads((report / "results.json").read_text())
    failing_should = [r["id"] for r in doc["requirements"] if r["severity"] == "should"
                      and any(s["cells"][r["id"]] in ("FAIL", "ERR") for s in doc["scenarios"])]  # fmt: skip
    assert shared["sev"] == "should" and shared["pass"] is False and shared["rows"] == failing_should
