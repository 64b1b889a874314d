"""`slopeland paper`: the document's claim verdicts against fresh runs, tables against the reference, closed forms.

The paper experiments fly once per module, through the CLI (15 landings); every claim in the claims table of
docs/paper-reproduction.md is recomputed from those runs and must carry the same holds / does not hold.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from slopeland.errors import ConfigError
from slopeland.verification.cosim.scenario import load_scenario_set, validate_scenario
from slopeland.verification.cosim.trace import Trace
from slopeland.verification.engine import default_scenarios_path
from slopeland.verification.monitors.results import ScenarioResult
from slopeland.verification.paper.claims import DECAY_RATIO_TOL, decay_numbers, evaluate_claims
from slopeland.verification.paper.command import paper_report
from slopeland.verification.paper.reference import (
    SETPOINTS_PER_S,
    SLOPES_DEG,
    TABLE1_RMSE_DIV,
    TABLE2,
    flat_id,
    slope_id,
)
from slopeland.verification.paper.runs import PaperRuns, check_paper_set, default_paper_scenarios_path, run_paper
from slopeland.verification.paper.tables import markdown_report, table1_rows, table2_rows

DOC = Path(__file__).resolve().parents[1] / "docs" / "paper-reproduction.md"
VERDICTS = {"holds": True, "does not hold": False}
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def doc_claims(text: str) -> dict[str, str]:
    """claim id -> holds column of the document's claims table (the table whose header has both columns)."""
    lines = text.splitlines()
    split = re.compile(r"(?<!\\)\|")
    for i, line in enumerate(lines):
        cells = [c.strip() for c in split.split(line)[1:-1]]
        if "claim id" in cells and "holds" in cells:
            id_col, holds_col = cells.index("claim id"), cells.index("holds")
            out: dict[str, str] = {}
            for row in lines[i + 2 :]:
                if not row.startswith("|"):
                    break
                cells = [c.strip() for c in split.split(row)[1:-1]]
                out[cells[id_col].strip("`")] = cells[holds_col]
            return out
    raise AssertionError(f"{DOC}: no table with 'claim id' and 'holds' columns")


DOC_CLAIMS = doc_claims(DOC.read_text(encoding="utf-8"))


pytestmark = pytest.mark.xdist_group("paper")
"""Under pytest-xdist every test of this file runs on one worker: its module-scoped runs fly once."""


@pytest.fixture(scope="module")
def paper_cli(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, Path, Path, dict, PaperRuns]:
    """ONE ``slopeland paper --out FOLDER --overwrite`` (in process) for the module, into a user's folder (files
    matching every layout pattern, links to a victim folder at paper.md and paper.json): its exit code, the
    folder, the victim, the victim's snapshot before, and the :class:`PaperRuns` the command flew (its own
    ``run_paper`` call, passed through unchanged), which the other tests read instead of flying the 15 again."""
    from hostile_inputs import snapshot, user_folder

    from slopeland.verification.cli import main
    from slopeland.verification.paper import command

    base = tmp_path_factory.mktemp("paper-cli")
    victim = base / "victim"
    folder = user_folder(base / "out", victim, ("paper.md", "paper.json"))
    before = snapshot(victim)
    flown: list[PaperRuns] = []

    def passed_through(*args, **kwargs) -> PaperRuns:
        flown.append(run_paper(*args, **kwargs))
        return flown[-1]

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(command, "run_paper", passed_through)
        code = main(["paper", "--out", str(folder), "--overwrite"])
    assert len(flown) == 1 and flown[0].results
    return code, folder, victim, before, flown[0]


@pytest.fixture(scope="module")
def runs(paper_cli: tuple[int, Path, Path, dict, PaperRuns]) -> PaperRuns:
    return paper_cli[4]


@pytest.fixture(scope="module")
def claims(runs: PaperRuns) -> dict[str, bool]:
    return {c.id: c.holds for c in evaluate_claims(runs)}


def test_every_paper_experiment_touched_down(runs: PaperRuns) -> None:
    assert len(runs.results) == 15
    for sid, result in runs.results.items():
        assert result.error is None, sid
        assert result.trace is not None and result.trace.metrics["end_reason"] == "touchdown", sid
        assert result.verdicts, f"{sid}: no requirement was checked"


def test_document_lists_exactly_the_computed_claims(claims: dict[str, bool]) -> None:
    assert list(DOC_CLAIMS) == list(claims)
    assert set(DOC_CLAIMS.values()) <= set(VERDICTS), DOC_CLAIMS


@pytest.mark.parametrize("claim_id", list(DOC_CLAIMS))
def test_document_verdict_matches_fresh_runs(claim_id: str, claims: dict[str, bool]) -> None:
    assert claim_id in claims, f"{DOC.name} lists an unknown claim {claim_id!r}"
    computed = "holds" if claims[claim_id] else "does not hold"
    assert DOC_CLAIMS[claim_id] == computed, f"{DOC.name} says {claim_id}: {DOC_CLAIMS[claim_id]}, runs: {computed}"


def test_shared_scenarios_equal_default_set() -> None:
    paper = {s.id: s.data for s in load_scenario_set(default_paper_scenarios_path())}
    default = {s.id: s.data for s in load_scenario_set(default_scenarios_path())}
    shared = set(paper) & set(default)
    assert len(shared) >= 13
    for sid in sorted(shared):
        assert paper[sid] == default[sid], sid


def test_paper_set_check_rejects_missing_or_misconfigured_experiments() -> None:
    path = default_paper_scenarios_path()
    scenarios = load_scenario_set(path)
    check_paper_set(scenarios, "paper.toml")
    with pytest.raises(ConfigError, match="paper-slope30-indi-driftoff' is missing"):
        check_paper_set([s for s in scenarios if s.id != "paper-slope30-indi-driftoff"], "paper.toml")
    wrong = {**next(s.data for s in scenarios if s.id == "paper-flat-sp0.2-pid"), "controller": {"name": "indi"}}
    mixed = [validate_scenario(wrong) if s.id == "paper-flat-sp0.2-pid" else s for s in scenarios]
    with pytest.raises(ConfigError, match=r"paper-flat-sp0.2-pid\): expected .* 'pid'"):
        check_paper_set(mixed, "paper.toml")


def test_indi_rmse_is_the_transient_from_hover(runs: PaperRuns) -> None:
    """From rest, y1 - theta* ~ -theta* exp(-k1 t); over T = ln(h0/h_td)/|theta*| that gives
    RMSE = |theta*| / sqrt(2 k1 T) (k1 = 1 1/s, h0 = 10 m, h_td = 0.1 m on flat ground)."""
    for sp in SETPOINTS_PER_S:
        trace = runs.trace(flat_id(sp, "indi"))
        k1 = trace.scenario["controller_resolved"]["k1_per_s"]
        closed = abs(sp) / math.sqrt(2.0 * k1 * float(trace.metrics["t_touchdown"]))
        assert runs.metric(flat_id(sp, "indi"), "rmse_div") == pytest.approx(closed, rel=0.06), sp


def _synthetic(h: np.ndarray, hdot: np.ndarray, t: np.ndarray, setpoint: float) -> PaperRuns:
    cols = {"t": t, "h": h, "hdot": hdot, "setpoint": np.full_like(t, setpoint), "alpha": np.zeros_like(t)}
    metrics = {"t_touchdown": float(t[-1]), "vz_touchdown": float(hdot[-1]), "vy_touchdown": 0.0}
    return PaperRuns({"x": ScenarioResult("x", {}, Trace(cols, {}, metrics, {}))})


def test_decay_definition_on_closed_forms() -> None:
    theta, h0 = -0.2, 10.0
    t = np.arange(0.0, math.log(h0 / 0.1) / -theta, 0.01)
    exact = _synthetic(h0 * np.exp(theta * t), theta * h0 * np.exp(theta * t), t, theta)
    numbers = decay_numbers(exact, "x")
    assert numbers["max_ratio_dev"] == pytest.approx(0.0, abs=1e-12)
    assert numbers["residual_fraction"] == pytest.approx(np.exp(theta * t[-1]), rel=1e-9)
    # constant-speed descent: the ratio leaves the band long before touchdown
    v = h0 / t[-1]
    linear = _synthetic(h0 - v * t, np.full_like(t, -v), t, theta)
    assert decay_numbers(linear, "x")["max_ratio_dev"] > DECAY_RATIO_TOL


def test_tables_pair_ours_with_the_published_values(runs: PaperRuns) -> None:
    t1 = {(r["controller"], r["setpoint_per_s"]): r for r in table1_rows(runs)}
    for controller, values in TABLE1_RMSE_DIV.items():
        for sp, paper in zip(SETPOINTS_PER_S, values, strict=True):
            row = t1[(controller, sp)]
            assert row["rmse_div_paper"] == paper
            assert row["rmse_div"] == runs.metric(flat_id(sp, controller), "rmse_div")
            assert row["rmse_div_ratio"] == pytest.approx(row["rmse_div"] / paper)
    t2 = {(r["controller"], r["slope_deg"]): r for r in table2_rows(runs)}
    for controller, metrics in TABLE2.items():
        for i, slope in enumerate(SLOPES_DEG):
            row = t2[(controller, slope)]
            assert row["y_drift_diff"] == pytest.approx(row["y_drift"] - metrics["y_drift"][i])
            assert row["phi_touchdown_deg"] == runs.metric(slope_id(slope, controller), "phi_touchdown_deg")
            assert row["vz_touchdown"] is not None and row["t_touchdown"] is not None


def test_markdown_report_has_every_row_and_claim(runs: PaperRuns) -> None:
    report = paper_report(runs)
    text = markdown_report(report)
    assert doc_claims(text) == {c["id"]: "holds" if c["holds"] else "does not hold" for c in report["claims"]}
    assert text.count("| indi |") == 6 and text.count("| pid |") == 6
    assert "0.0569" in text and "-1.75" in text  # published values beside ours


def test_cli_writes_markdown_json_and_figures(paper_cli: tuple[int, Path, Path, dict, PaperRuns],
                                             claims: dict[str, bool]) -> None:  # fmt: skip
    """Into a user's folder (files matching every layout pattern, links to a victim folder at paper.md and
    paper.json) with --overwrite: the links are replaced, every user and victim file is byte-identical (the
    refusal without --overwrite: tests/test_hostile.py)."""
    from hostile_inputs import USER_FILES, snapshot

    code, tmp_path, victim, before, _ = paper_cli
    assert code == 0
    after = snapshot(tmp_path)
    assert {name: after[name] for name in USER_FILES} == USER_FILES and snapshot(victim) == before
    assert not (tmp_path / "paper.md").is_symlink() and not (tmp_path / "paper.json").is_symlink()
    for name in ("fig2_horizontal.png", "fig3_slopes.png", "fig4_trajectories.png"):
        assert (tmp_path / name).read_bytes()[:8] == PNG_MAGIC, name
    data = json.loads((tmp_path / "paper.json").read_text())
    assert {c["id"]: c["holds"] for c in data["claims"]} == claims
    assert len(data["table1"]) == 6 and len(data["table2"]) == 6 and len(data["fig4_drift_off"]) == 3
    assert doc_claims((tmp_path / "paper.md").read_text()) == DOC_CLAIMS
    text = (tmp_path / "paper.md").read_text()
    assert all(f"]({name})" in text for name in ("fig2_horizontal.png", "fig3_slopes.png", "fig4_trajectories.png"))
    page = (tmp_path / "paper.html").read_text()
    assert page.count('src="data:image/png;base64,') == 3 and 'src="fig' not in page
    assert page.count("<table>") >= 4 and "0.0569" in page  # the tables, with the published values


def test_the_figures_legends_cover_no_plotted_line(runs: PaperRuns, tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:  # fmt: skip
    """Figs. 2-4 as drawn from the module's runs: no legend box holds a point of a line of its panel or overlaps
    another panel."""
    from legend_support import legends_over_data
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from slopeland.verification.paper import figures

    drawn = []

    def keep(fig, path: Path) -> Path:
        FigureCanvasAgg(fig)
        drawn.append(fig)
        return path

    monkeypatch.setattr(figures, "_save", keep)
    figures.write_figures(runs, tmp_path)
    assert len(drawn) == 3
    assert {i: legends_over_data(fig) for i, fig in enumerate(drawn, start=2)} == {2: [], 3: [], 4: []}
