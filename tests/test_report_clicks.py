"""The verify report clicked through as a user does it: Selenium drives Debian's Chromium through its chromedriver
(``make system-deps``, run by ``.ci/run``; no browser download). Without them these tests fail, never skip.

Each filter is changed by real input (an option chosen, text typed, a box clicked) and every section of the page
is read back: the matrix rows and columns, the scenario keys and sections, the gating and non-gating tables with
their counts. The expected sections are computed here from results.json by the documented filter rules
(docs/reports.md), not read from the page. Also: a click on every failing cell lands its row below the sticky
filter bar, no element is wider than its box at 1,400 px, and every failed requirement shows its overlay plot.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from conftest import slopeland_in_process
from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.by import By
from selenium.webdriver.remote.webdriver import WebDriver
from selenium.webdriver.support.ui import Select

WIDTH_PX = 1400
FAILING = {"FAIL", "unverifiable", "ERR"}
"""The statuses that fail a cell (docs/reports.md)."""

pytestmark = pytest.mark.xdist_group("default-verify")

READ = """
const shown = e => !e.closest('.hidden');
const matrixCols = [...document.querySelectorAll('table.matrix thead th[data-col]')].filter(shown)
  .map(th => th.querySelector('a').title);
const table = id => [...document.querySelectorAll(id + ' tr.filterable')].filter(shown).map(tr => ({
  req: tr.dataset.req, n: +tr.querySelector('span.n').textContent,
  ids: [...tr.querySelectorAll('span.fs')].filter(shown).map(s => s.querySelector('a').title)}));
const count = id => {
  const c = document.querySelector(`span.count[data-of="${id}"]`);
  return c ? +c.textContent : null;
};
return {
  rows: [...document.querySelectorAll('table.matrix tbody tr')].filter(shown).map(tr => tr.dataset.req),
  cols: matrixCols,
  keys: [...document.querySelectorAll('#scenario-keys tr[data-scn]')].filter(shown)
    .map(tr => tr.querySelector('td:nth-child(2)').textContent),
  sections: [...document.querySelectorAll('#scenario-list > details')].filter(shown)
    .map(d => d.querySelector('summary span[id]').id.replace(/^scn-/, '')),  // (the default ids are safe names)
  gating: table('#gating-table'), gatingCount: count('#gating-table'),
  nongating: table('#nongating-table'), nongatingCount: count('#nongating-table'),
  hash: location.hash,
};
"""


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory) -> Iterator[WebDriver]:
    chromium, driver = shutil.which("chromium"), shutil.which("chromedriver")
    assert chromium and driver, "no Chromium or chromedriver: `make system-deps` (Debian's chromium, chromium-driver)"
    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for flag in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        f"--window-size={WIDTH_PX},1000",
        f"--user-data-dir={tmp_path_factory.mktemp('chromium')}",
    ):
        options.add_argument(flag)  # fmt: skip
    with webdriver.Chrome(service=Service(driver), options=options) as session:
        yield session


@pytest.fixture(scope="module")
def report(default_verify: tuple[int, Path]) -> Path:
    """The session's one verify run of the default set (conftest.py)."""
    return default_verify[1]


@pytest.fixture(scope="module")
def doc(report: Path) -> dict[str, Any]:
    return json.loads((report / "results.json").read_text())


def _open(browser: WebDriver, page: Path) -> None:
    browser.get(page.as_uri())
    browser.execute_script("window.scrollTo(0, 0)")


def _expected(doc: dict[str, Any], sev: str = "", req: str = "", tag: str = "", off: tuple[str, ...] = (),
              gating_only: bool = False) -> dict[str, Any]:  # fmt: skip
    """The sections as the documented filters leave them, from results.json: a requirement row shows when it
    matches severity and id and has a kept cell in a kept column; a scenario (matrix column, keys row, section)
    when one of its cells is kept in a shown row; a summary row lists its failing scenarios with the kept tag and
    status (gating only: the gating table alone)."""
    statuses = {"PASS", "n/a", *FAILING} - set(off)
    severity = {r["id"]: r["severity"] for r in doc["requirements"]}
    scenarios = [s for s in doc["scenarios"] if not tag or tag in s["tags"]]

    def gates(rid: str, s: dict) -> bool:
        return severity[rid] == "must" and not s["baseline"]

    def kept(rid: str, s: dict) -> bool:
        status = s["cells"][rid]
        return status in statuses and (not gating_only or (status in FAILING and gates(rid, s)))

    rows = [rid for rid in severity if (not sev or severity[rid] == sev) and req.lower() in rid.lower()
            and any(kept(rid, s) for s in scenarios)]  # fmt: skip
    cols = [s["id"] for s in scenarios if any(kept(rid, s) for rid in rows)]

    def summary(gating: bool) -> list[dict[str, Any]]:
        out = []
        for rid in severity:
            if (sev and severity[rid] != sev) or req.lower() not in rid.lower() or (gating_only and not gating):
                continue
            ids = [s["id"] for s in scenarios if s["cells"][rid] in FAILING & statuses and gates(rid, s) == gating]
            if ids:
                out.append({"req": rid, "n": len(ids), "ids": ids})
        return out

    return {"rows": rows, "cols": cols, "gating": summary(True), "nongating": summary(False)}


def _check(state: dict[str, Any], expected: dict[str, Any]) -> None:
    assert state["rows"] == expected["rows"]
    assert state["cols"] == state["keys"] == state["sections"] == expected["cols"]
    for table in ("gating", "nongating"):
        got = [{**row, "ids": sorted(row["ids"])} for row in state[table]]
        assert got == [{**row, "ids": sorted(row["ids"])} for row in expected[table]], table
        assert state[f"{table}Count"] in (None, len(state[table])), table


def _choose(browser: WebDriver, select_id: str, value: str) -> None:
    """Choose ``value`` in a select as a user does: the list opened by a click, the option clicked."""
    select = browser.find_element(By.ID, select_id)
    select.click()
    Select(select).select_by_value(value)
    assert select.get_attribute("value") == value


ACTIONS = {
    "severity should": ({"sev": "should"}, lambda b: _choose(b, "f-sev", "should")),
    "requirement td-00": ({"req": "td-00"}, lambda b: b.find_element(By.ID, "f-req").send_keys("td-00")),
    "tag sensing": ({"tag": "sensing"}, lambda b: _choose(b, "f-tag", "sensing")),
    "PASS off, gating only": ({"off": ("PASS",), "gating_only": True}, lambda b: (
        b.find_element(By.CSS_SELECTOR, "input.f-status[value='PASS']").click(),
        b.find_element(By.ID, "f-gating").click())),
    "must, PASS and n/a off": ({"sev": "must", "off": ("PASS", "n/a")}, lambda b: (
        _choose(b, "f-sev", "must"), b.find_element(By.CSS_SELECTOR, "input.f-status[value='PASS']").click(),
        b.find_element(By.CSS_SELECTOR, "input.f-status[value='n/a']").click())),
    "FAIL off, tag paper": ({"off": ("FAIL",), "tag": "paper"}, lambda b: (
        b.find_element(By.CSS_SELECTOR, "input.f-status[value='FAIL']").click(),
        _choose(b, "f-tag", "paper"))),
}  # fmt: skip


@pytest.mark.parametrize("action", list(ACTIONS))
def test_each_filter_changes_every_section_consistently(browser: WebDriver, report: Path, doc: dict,
                                                         action: str) -> None:  # fmt: skip
    """A filter set by input: the matrix, the scenario keys and sections, the gating and non-gating tables and
    their counts show what results.json says they must, the same scenarios everywhere."""
    settings, act = ACTIONS[action]
    _open(browser, report / "report.html")
    before = browser.execute_script(READ)
    _check(before, _expected(doc))
    act(browser)
    after = browser.execute_script(READ)
    expected = _expected(doc, **settings)
    assert after["rows"] != before["rows"] or after["cols"] != before["cols"], "the filter changed nothing"
    _check(after, expected)
    assert after["hash"].startswith("#filter:")  # the state is a link


def test_a_click_on_failing_cells_lands_their_rows_below_the_sticky_bar(browser: WebDriver, report: Path) -> None:
    """Twelve failing cells across the matrix clicked (every one is followed by tests/test_report_page.py): the
    row each links to is shown, below the filter bar, not under it."""
    _open(browser, report / "report.html")
    links = browser.find_elements(By.CSS_SELECTOR, "table.matrix td.cell a")  # (following one reloads nothing)
    assert len(links) > 12
    under = []
    for link in (links[round(k * (len(links) - 1) / 11)] for k in range(12)):
        browser.execute_script("arguments[0].scrollIntoView({block: 'center'})", link)
        link.click()
        top, bar, visible = browser.execute_script("""
          const t = document.getElementById(decodeURIComponent(location.hash.slice(1)));
          return [t.getBoundingClientRect().top, document.querySelector('.filters').getBoundingClientRect().bottom,
                  t.offsetParent !== null];""")  # fmt: skip
        if not visible or top < bar - 0.5:
            under.append(browser.current_url.split("#")[1])
    assert under == [], f"{len(under)} rows land under the bar or hidden, e.g. {under[:3]}"


def test_no_element_is_wider_than_its_box_at_1400_px(browser: WebDriver, report: Path) -> None:
    """Every <details> opened: no element's content overflows its box sideways (scrollWidth > clientWidth)."""
    _open(browser, report / "report.html")
    wide = browser.execute_script("""
      document.querySelectorAll('details').forEach(d => d.open = true);
      return [...document.querySelectorAll('body, body *')].filter(e => e.clientWidth > 0 &&
        e.scrollWidth > e.clientWidth + 1).map(e => e.tagName + (e.id ? '#' + e.id : '') + '.' + e.className);""")
    assert wide == []


def test_every_failed_requirement_shows_its_overlay_plot(browser: WebDriver, tmp_path: Path) -> None:
    """A verify with plots of the default scenario failing the most requirements: each failed requirement's
    section carries its overlay, an image the browser decoded."""
    out = tmp_path / "verify"
    done = slopeland_in_process("verify", "-k", "sense-noise-slope20-indi", "--out", out, "--jobs", "1", "--no-rrd")
    assert done.returncode == 1, done.stderr
    doc = json.loads((out / "results.json").read_text())
    failed = sorted({rid for s in doc["scenarios"] for rid, cell in s["cells"].items() if cell == "FAIL"})
    assert len(failed) >= 10
    _open(browser, out / "report.html")
    shown = browser.execute_async_script("""
      const done = arguments[arguments.length - 1];
      document.querySelectorAll('details').forEach(d => d.open = true);
      const images = [...document.querySelectorAll("img[alt^='failing scenarios of ']")];
      images.forEach(i => i.loading = 'eager');
      Promise.all(images.map(i => i.decode().catch(() => null))).then(() => done(
        images.filter(i => i.naturalWidth > 0).map(i => i.alt.replace('failing scenarios of ', ''))));""")
    assert sorted(shown) == failed
