"""Campaign summaries and reports on small synthetic record sets: not-evaluable counts, the worst-first rule,
dispersed values beside each worst case, histograms and sensitivity plots; the throttled progress line; the
manifest hashing every requirement file of repeatable sources."""

from __future__ import annotations

import hashlib
import io
import json
import re
from pathlib import Path

import numpy as np

from slopeland.verification.campaign import report
from slopeland.verification.campaign.report import write_campaign_html, write_histograms, write_sensitivity
from slopeland.verification.campaign.summary import select_kept, summarize_records
from slopeland.verification.progress import Progress

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
REQ = {"id": "TD-5", "title": "Touchdown in time", "severity": "must", "unit": "s", "applies_to": ["all"]}
OTHER = {"id": "ACT-1", "title": "Thrust", "severity": "must", "unit": "N", "applies_to": ["all"]}


def record(k: int, t_touchdown: float | None, end_s: float, slope: float) -> dict:
    """A landing that touches down at ``t_touchdown`` (None: never), limit 60 s; ended at ``end_s``."""
    margin = None if t_touchdown is None else 60.0 - t_touchdown
    reason = "t_touchdown undefined, no touchdown: event never happened" if margin is None else "ok"
    verdicts = [
        {"requirement_id": "TD-5", "scenario_id": f"c-{k}", "passed": margin is not None and margin >= 0,
         "margin": margin, "unit": "s", "t_worst_s": t_touchdown, "reason": reason, "severity": "must"},
        {"requirement_id": "ACT-1", "scenario_id": f"c-{k}", "passed": True, "margin": 1.0 + k, "unit": "N",
         "t_worst_s": 0.0, "reason": "ok", "severity": "must"},
    ]  # fmt: skip
    events = {"touchdown": t_touchdown, "end": end_s, "roll_engaged": None, "drift_engaged": None}
    metrics = {"end_reason": "touchdown" if t_touchdown is not None else "envelope"}
    return {"index": k, "id": f"c-{k}", "error": None, "metrics": metrics, "events": events, "verdicts": verdicts,
            "values": {"slope_deg": slope, "h0_m": 2.0 + k, "controller.name": "indi"}}  # fmt: skip


RECORDS = [
    record(0, 20.0, 20.0, 5.0),
    record(1, None, 40.0, 25.0),  # no touchdown, ended at 40 s
    record(2, 70.0, 70.0, 10.0),  # late: fails with margin -10
    record(3, None, 3.5, 29.0),  # no touchdown, ended earliest: the worst of all
    record(4, 59.0, 59.0, 1.0),
    record(5, None, 3.5, 12.0),  # ties with 3 on the end time: index decides
]


def summary() -> dict:
    return summarize_records(RECORDS, [REQ, OTHER], lambda k: f"replay {k}", worst_n=6)


def test_not_evaluable_counts_the_records_without_touchdown_and_ranks_them_first() -> None:
    row = summary()["requirements"][0]
    no_touchdown = [r["index"] for r in RECORDS if r["events"]["touchdown"] is None]
    assert row["not_evaluable"] == len(no_touchdown) == 3
    assert (row["passed"], row["failed"], row["failed_with_margin"]) == (2, 4, 1)
    # rule: no margin first, earlier end first, index breaks ties; then the smallest margins
    assert [w["index"] for w in row["worst"]] == [3, 5, 1, 2, 4, 0]
    assert row["worst"][0]["values"] == {"slope_deg": 29.0, "h0_m": 5.0, "controller.name": "indi"}
    assert row["worst"][0]["end_reason"] == "envelope" and row["worst"][0]["replay"] == "replay 3"
    assert select_kept(RECORDS, keep_worst=1, keep_failures=2) == [0, 3, 5]  # ACT-1's worst (0) and 2 failures


def test_histograms_sensitivity_and_page_show_not_evaluable(tmp_path: Path) -> None:
    doc = summary()
    histograms = write_histograms(tmp_path / "h", RECORDS, doc)
    sensitivity = write_sensitivity(tmp_path / "s", RECORDS, doc)
    assert set(histograms) == set(sensitivity) == {"TD-5", "ACT-1"}
    assert all(p.read_bytes()[:8] == PNG_MAGIC for p in [*histograms.values(), *sensitivity.values()])
    page = write_campaign_html(tmp_path / "campaign.html", doc, {"name": "small"},
                               {"histogram": histograms, "sensitivity": sensitivity}, None).read_text()  # fmt: skip
    rates = page[page.index("id='rates'") : page.index("id='requirements'")]
    assert "<td class='num'>2/6</td><td class='num'>1</td><td class='num'>3</td>" in rates  # passed, failed, n/e
    assert page.count("data:image/png;base64,") == 4 and "src='histograms/" not in page
    assert (
        "slope_deg = 29" in page
        and "<code class='cmd'><span class='nw'>replay</span> <span class='nw'>3</span>" in page
    )


def test_worst_rows_link_the_kept_landings_files_and_wrap_commands_at_separators_only(tmp_path: Path) -> None:
    """A worst case that was re-simulated links its plot, recording and trace; a replay command breaks after its
    path separators (wbr), not inside a name."""
    doc = summary()
    for row in doc["requirements"]:
        for w in row["worst"]:
            w["replay"] = f"slopeland run --campaign /a/very/long/path/spec.toml --index {w['index']}"
    files = {3: {"plot": "report/plots/3_small-00003.png", "recording": "report/recordings/small-00003.rrd"}}
    page = write_campaign_html(tmp_path / "campaign.html", doc, {"name": "small"}, {}, None, files).read_text()
    row3 = next(line for line in page.split("<tr>") if line.startswith("<td class='num'>#3</td>"))
    assert "<a href='report/plots/3_small-00003.png'>plot</a>" in row3
    assert "<a href='report/recordings/small-00003.rrd'>recording</a>" in row3
    code = re.search(r"<code class='cmd'>(.*?)</code>", row3).group(1)
    assert re.sub(r"<[^>]+>", "", code) == "slopeland run --campaign /a/very/long/path/spec.toml --index 3"
    assert "<span class='nw'>--index</span>" in code and code.count("<wbr>") == 5  # breaks after each "/" only
    row5 = next(line for line in page.split("<tr>") if line.startswith("<td class='num'>#5</td>"))
    assert "<td>&ndash;</td>" in row5  # not kept: no files


def test_every_sensitivity_point_lies_inside_its_panel(tmp_path: Path) -> None:
    """Each panel's limits are fitted to its own parameter's values (the points are set after the layout, which
    matplotlib does not refit: the panels once all showed -0.05..0.05) and the shared margin axis shows every
    margin and the not-evaluable marks below them, for each requirement drawn into the one reused figure."""
    doc = summary()
    for requirement_id, unit in (("TD-5", "s"), ("ACT-1", "N")):
        row = next(r for r in doc["requirements"] if r["id"] == requirement_id)
        pairs = [(r, v) for r in RECORDS for v in r["verdicts"] if v["requirement_id"] == requirement_id]
        margin = np.array([np.nan if v["margin"] is None else v["margin"] for _, v in pairs], dtype=float)
        x = {name: np.array([float(r["values"][name]) for r, _ in pairs]) for name in ("slope_deg", "h0_m")}
        report.sensitivity(
            tmp_path / f"{requirement_id}.png", row, x, margin, np.array([v["passed"] for _, v in pairs])
        )
        _fig, panels = report._sensitivity_layout(("slope_deg", "h0_m"))
        for panel, values in zip(panels, x.values(), strict=True):
            (x0, x1), (y0, y1) = panel.ax.get_xlim(), panel.ax.get_ylim()
            points = np.concatenate([np.column_stack(c.get_data()) for c in (panel.passes, panel.failures,
                                                                             panel.not_evaluable)])  # fmt: skip
            assert len(points) == len(values) and x0 < values.min() and values.max() < x1
            assert (y0 < points[:, 1]).all() and (points[:, 1] < y1).all(), (requirement_id, y0, y1, points)
        assert panels[0].ax.get_ylabel() == f"margin [{unit}]"


def test_progress_separates_must_and_should_and_is_throttled_off_a_terminal() -> None:
    stream = io.StringIO()
    progress = Progress(1000, label="landings", stream=stream, categories=("must failed", "should failed"))
    for k in range(1000):
        progress.update((k % 4 == 0, True))
    progress.close()
    lines = stream.getvalue().splitlines()
    assert 1 <= len(lines) <= 5, len(lines)  # at most LINES_PER_S a second, and the last one
    assert "1000/1000 landings, 250 must failed, 1000 should failed" in lines[-1]


def test_campaign_manifest_hashes_every_requirement_file(tmp_path: Path) -> None:
    from slopeland.fmus.build import ensure_fmu
    from slopeland.verification.campaign.command import CampaignOptions
    from slopeland.verification.campaign.prepare import check_inputs
    from slopeland.verification.monitors.requirements import default_requirements_path

    extra = tmp_path / "landing.toml"  # the same name as the built-in file: both must be hashed
    extra.write_text(
        '[MINE-001]\ntitle="t"\ntext="t"\nrationale="r"\nseverity="should"\napplies_to=["all"]\nunit="m"\n'
        'metric="y_drift"\nop="abs<="\nthreshold=1.0\n'
    )
    opts = CampaignOptions(spec="dispersed", out=tmp_path / "c", samples=2, requirements=("builtin", str(extra)))
    hashes = json.loads(check_inputs(opts, ensure_fmu(3)).inputs.requirements_sha256)
    files = [*sorted(default_requirements_path().glob("*.toml")), extra]
    assert sorted(hashes.values()) == sorted(hashlib.sha256(f.read_bytes()).hexdigest() for f in files)
    assert len(hashes) == len(files)


def test_a_group_passes_jointly_only_where_its_requirements_apply() -> None:
    """The joint rate of a requirement file's group: every verdict of the group passed, errored landings
    counted as failures; a group with no verdict in any landing (another controller's requirements) has no rate."""
    from types import SimpleNamespace

    from slopeland.verification.campaign.summary import group_pass_rates

    metas = [SimpleNamespace(id="TD-5", severity="must", source="/r/landing.toml"),
             SimpleNamespace(id="ACT-1", severity="should", source="/r/landing.toml"),
             SimpleNamespace(id="EST-1", severity="must", source="/r/estimation.toml")]  # fmt: skip
    errored = {"index": 6, "id": "c-6", "error": "worker crashed", "metrics": None, "events": None, "verdicts": []}
    groups = group_pass_rates([*RECORDS, errored], metas)
    passed = sum(all(v["passed"] for v in r["verdicts"]) for r in RECORDS)  # TD-5 and ACT-1 both passed
    assert groups["landing"]["passed"] == groups["landing (must)"]["passed"] == passed == 2
    assert groups["landing"]["scenarios"] == 7  # the errored landing counts as a failure
    assert "estimation" not in groups and "estimation (must)" not in groups  # applies to none: no 7/7


def test_sensitivity_panels_name_each_parameter_with_its_unit():
    """plant.m, plant.Ixx and plant.tau_u1 had no unit on their axis; the fields that carry one in their name
    keep it there."""
    from slopeland.verification.campaign.report import _sensitivity_layout, parameter_label

    assert [parameter_label(n) for n in ("plant.m", "plant.Ixx", "plant.tau_u1", "slope_deg")] == [
        "plant.m [kg]", "plant.Ixx [kg.m2]", "plant.tau_u1 [s]", "slope_deg"]  # fmt: skip
    _, panels = _sensitivity_layout(("plant.m", "sensors.camera_delay_s"))
    assert [p.ax.get_xlabel() for p in panels] == ["plant.m [kg]", "sensors.camera_delay_s"]


def test_no_legend_of_a_campaign_or_falsify_figure_covers_data(tmp_path: Path, monkeypatch) -> None:
    """The histogram keys its colours in its axis label (no legend); the convergence figure's legend (a failure
    without a margin) sits above its panel, clear of every line and panel."""
    from legend_support import legends_over_data

    from slopeland.verification.campaign.report import _histogram_layout
    from slopeland.verification.falsify import convergence

    write_histograms(tmp_path / "h", RECORDS, summary())
    fig = _histogram_layout()[0]
    assert [ax.get_legend() for ax in fig.axes] == [None, None] and "green: pass" in fig.axes[1].get_xlabel()
    entries = {"LND-TD-001": {"convergence": [[1, 0.4], [8, 0.39], [9, -1e9]], "unit": "m/s", "falsified": True},
               "LND-ACT-001": {"convergence": [[1, 2.0], [9, 0.5]], "unit": "N", "falsified": False}}  # fmt: skip
    drawn = []
    save = convergence.save_png
    monkeypatch.setattr(convergence, "save_png", lambda f, path, dpi: drawn.append(f) or save(f, path, dpi))
    convergence.plot_convergence(tmp_path / "c.png", entries, "portfolio", 9)
    assert drawn[0].axes[0].get_legend() is not None and legends_over_data(drawn[0]) == []
