"""JUnit XML for CI: one ``<testsuite>`` per scenario, one ``<testcase>`` per (requirement, scenario).

A suite per scenario keeps a scenario's properties (key, tags, baseline) in one place and groups what one
simulation showed. Test cases: ``classname`` = scenario id, ``name`` = requirement id, ``time`` = 0 (monitors
are not timed per verdict; the suite's ``time`` is the scenario's ``wall_s`` metric when known).
A CI gates on what slopeland gates on: a FAIL or ERR cell that sets the exit code (a "must" requirement on a
non-baseline scenario) is a ``<failure>`` (``type`` = severity) or ``<error>``; a non-gating one (baseline
scenario, "should" requirement) is a passing test case whose ``<properties>`` say ``gating=false``, the verdict
and the margin; n/a is ``<skipped>``. Every test case with a verdict carries those properties. ``strict=True``
(``--junit-strict``) writes every FAIL as a failure and every ERR as an error, whatever it gates. The elements
come from :data:`~slopeland.verification.reports.model.STATUSES` (``junit``), so a new status is one entry there.
Characters XML 1.0 does not allow (from ids, tags, reasons) are written as ``\\uXXXX`` (:func:`xml_text`), so
the file is always well-formed.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from ..monitors.results import RunResults, ScenarioResult
from ..monitors.verdict import Verdict
from ..outdir import replacing
from .model import (
    STATUSES,
    UNVERIFIABLE,
    Cell,
    ReportView,
    RequirementInfo,
    build_view,
    gates,
    not_exercised,
    where_text,
)

_COUNTS = {"failures": "failure", "errors": "error", "skipped": "skipped"}
"""Count attribute -> child element of a test case that it counts."""


def write_junit(path: str | Path, results: RunResults, requirements_meta: Sequence[Any] = (), *,
                strict: bool = False, view: ReportView | None = None) -> Path:  # fmt: skip
    """Write the JUnit XML of ``results`` (:func:`junit_xml`) into ``path``."""
    with replacing(path) as tmp:
        tmp.write_bytes(junit_xml(results, requirements_meta, strict=strict, view=view))
    return Path(path)


def junit_xml(results: RunResults, requirements_meta: Sequence[Any] = (), *, strict: bool = False,
              view: ReportView | None = None) -> bytes:  # fmt: skip
    """The JUnit XML of ``results`` (UTF-8, with its declaration); ``requirements_meta`` adds rows without
    verdicts (n/a).

    ``view``: the :class:`ReportView` of ``results`` and ``requirements_meta`` when already built.
    """
    view = build_view(results, requirements_meta) if view is None else view
    root = ET.Element("testsuites", name="slopeland verify")
    idle = not_exercised(view)
    if any(idle.values()):  # requirements and scenarios that no (requirement, scenario) pair exercised
        props = ET.SubElement(root, "properties")
        for kind, ids in idle.items():
            ET.SubElement(props, "property", name=f"not_exercised_{kind}", value=",".join(ids))
    for s in view.scenarios:
        root.append(_suite(view, s, strict))
    _set_counts(root, root.iter("testcase"))
    root.set("time", f"{sum(float(suite.get('time', 0)) for suite in root.iter('testsuite')):.3f}")
    for element in root.iter():
        element.text = xml_text(element.text)
        for name, value in element.attrib.items():
            element.set(name, xml_text(value))
    ET.indent(root)
    return ET.tostring(root, encoding="utf-8", xml_declaration=True)


_NOT_XML = re.compile("[^\t\n\r\x20-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")
"""Characters XML 1.0 does not allow (C0 controls other than tab, newline and carriage return, surrogates,
U+FFFE and U+FFFF): not even as character references."""


def xml_text(text: str | None) -> str | None:
    """``text`` with every character XML 1.0 does not allow written as ``\\uXXXX`` (readable, well-formed)."""
    if text is None or not _NOT_XML.search(text):
        return text
    return _NOT_XML.sub(lambda m: f"\\u{ord(m.group()):04x}", text)


def _suite(view: ReportView, s: ScenarioResult, strict: bool) -> ET.Element:
    suite = ET.Element("testsuite", name=s.scenario_id)
    props = ET.SubElement(suite, "properties")
    for name, value in (
        ("key", view.keys[s.scenario_id]),
        ("tags", ",".join(s.tags)),
        ("baseline", "true" if s.baseline else "false"),
    ):
        ET.SubElement(props, "property", name=name, value=value)
    wall = s.trace.metrics.get("wall_s") if s.trace is not None else None
    suite.set("time", f"{wall or 0.0:.3f}")
    for r in view.requirements:
        suite.append(_case(r, s, view.cell(r.id, s.scenario_id), strict))
    _set_counts(suite, suite.iter("testcase"))
    return suite


def _case(r: RequirementInfo, s: ScenarioResult, cell: Cell, strict: bool) -> ET.Element:
    """One test case; its child element from the status table, unless the cell fails without gating."""
    case = ET.Element("testcase", classname=s.scenario_id, name=r.id, time="0")
    status = STATUSES[cell.status]
    gating = gates(r, s)
    if cell.verdict is not None or cell.failing:
        props = ET.SubElement(case, "properties")
        margin = None if cell.verdict is None else cell.verdict.margin
        for name, value in (("gating", str(gating and cell.failing).lower()), ("verdict", cell.status),
                            ("margin", "" if margin is None else repr(float(margin))),
                            ("severity", r.severity)):  # fmt: skip
            ET.SubElement(props, "property", name=name, value=value)
    element = status.junit if (strict or gating or not status.failing) else None
    if element == "failure" and cell.verdict is not None:
        v = cell.verdict
        ET.SubElement(case, "failure", message=failure_message(v), type=v.severity).text = _failure_details(
            v, s.baseline
        )
    elif element in ("failure", "error"):
        kind = "Unverifiable" if cell.status == UNVERIFIABLE else "ScenarioError" if element == "error" else r.severity
        ET.SubElement(case, element, message=f"scenario did not complete: {s.error}" if s.error else cell.reason,
                      type=kind)  # fmt: skip
    elif element is not None:
        ET.SubElement(case, element, message=cell.reason or "not applicable to this scenario")
    return case


def _set_counts(element: ET.Element, test_cases: Iterable[ET.Element]) -> None:
    """Set the tests/failures/errors/skipped attributes of ``element`` from ``test_cases``."""
    cases = list(test_cases)
    element.set("tests", str(len(cases)))
    for attribute, child in _COUNTS.items():
        element.set(attribute, str(sum(case.find(child) is not None for case in cases)))


def failure_message(v: Verdict) -> str:
    """``margin -0.3 1/s at t = 4.21 s: <reason>``."""
    return f"{where_text(v)}: {v.reason}"


def _failure_details(v: Verdict, baseline: bool) -> str:
    fields = {
        "requirement": v.requirement_id,
        "scenario": v.scenario_id,
        "severity": v.severity,
        "margin": v.margin,
        "unit": v.unit,
        "t_worst_s": v.t_worst_s,
        "baseline": str(baseline).lower(),
        "reason": v.reason,
    }
    return "\n".join(f"{k}: {value}" for k, value in fields.items())
