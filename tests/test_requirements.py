"""Requirement specs: loading and its errors, vacuity, metric margins, and the default set against RTAMT."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from python_calls import python_calls

from slopeland.errors import SpecError
from slopeland.verification.cosim.trace import Trace
from slopeland.verification.monitors import requirements as rq
from slopeland.verification.monitors.stl import parse

DEFAULT_SET = Path(__file__).resolve().parents[1] / "requirements"
TAGS = {"paper", "horizontal", "sloped", "indi", "pid", "baseline", "sensing", "noise", "delay", "drift_off",
        "indi-flow", rq.BEYOND_ENVELOPE}  # fmt: skip
SIGNALS = {
    # trace.py standard columns
    *("t", "Y", "Z", "phi", "vY", "vZ", "omega", "h", "h_L", "h_R", "hdot", "hdot_L", "hdot_R"),
    *("div_L", "div_R", "ventral_flow", "u1_applied", "u2_applied", "contact", "setpoint", "alpha"),
    *("meas_div_L", "meas_div_R", "meas_ventral_flow", "meas_phi", "meas_omega", "meas_h", "meas_alpha"),
    *("u1", "u2", "phi_deg", "alpha_deg", "roll_error_deg", "track_error", "u1_demand", "u2_demand"),
    # controller signals
    *("y1", "y2", "y3", "y1_dot", "y2_dot", "nu1", "nu2", "nu3", "du1", "du2", "du1_drift"),
    *("roll_engaged", "drift_engaged", "h_est", "alpha_est", "abort"),
}
COMMON = """title = "t"
text = "x"
rationale = "r"
severity = "must"
applies_to = ["all"]
unit = "m/s"
"""
METRIC = 'metric = "vz_touchdown"\nop = "abs<="\nthreshold = 0.5\n'


def landing_trace(n: int = 300, dt: float = 0.05) -> Trace:
    """Closed-form sloped landing: divergence settles on -0.2 1/s, roll engages at 10 s, touchdown at 14 s."""
    t = np.arange(n) * dt
    div = -0.2 * (1.0 - np.exp(-t / 0.8)) + 0.01 * np.sin(2.0 * t)
    rolling = t >= 10.0
    columns = {
        "t": t,
        "div_L": div - 0.005 * np.cos(t),
        "div_R": div + 0.005 * np.cos(t),
        "setpoint": np.full(n, -0.2),
        "u1": 2.6 + 0.5 * np.sin(t),
        "u2": 0.15 * np.sin(0.5 * t),
        "u1_demand": 2.6 + 0.5 * np.sin(t),
        "u2_demand": 0.25 * np.sin(0.5 * t),  # beyond the 0.21 N.m band for part of each period
        "alpha_deg": np.full(n, 20.0),
        "phi_deg": np.where(rolling, 20.0 * (1.0 - np.exp(-(t - 10.0) / 0.7)) + 0.5, 0.0),
        "h": 10.0 * np.exp(-0.2 * t) + 0.2,
        "roll_engaged": rolling.astype(float),
        "h_est": (10.0 * np.exp(-0.2 * t) + 0.2) * (1.0 + 0.03 * np.sin(t)),  # a flow-only controller's estimates
        "alpha_est": np.radians(20.0) + 0.01 * np.cos(t),
        "abort": (t >= 12.0).astype(float),  # (an abort before the touchdown: the envelope checks have windows)
    }
    events = {"roll_engaged": 10.0, "drift_engaged": 10.5, "abort": 12.0, "touchdown": 14.0, "descent_end": 14.0,
              "end": float(t[-1])}  # fmt: skip
    metrics = {
        "touchdown": True,
        "t_touchdown": 14.0,
        "vz_touchdown": -0.62,
        "vy_touchdown": 0.05,
        "roll_error_touchdown_deg": 0.5,
        "other_foot_gap_m": 0.01,
        "y_drift": -0.3,
        "rmse_div": 0.04,
        "rmse_y2": None,
    }
    return Trace(columns, events, metrics, {"id": "synthetic"})


def load_one(tmp_path: Path, body: str, req_id: str = "LND-X-001") -> rq.Requirement:
    path = tmp_path / "spec.toml"
    path.write_text(f"[{req_id}]\n{body}")
    (requirement,) = rq.load_requirements(path)
    return requirement


def rtamt_at_start(formula: str, columns: dict[str, np.ndarray], dt: float) -> float:
    """RTAMT's discrete-time offline robustness at the first sample."""
    rtamt = pytest.importorskip("rtamt")
    spec = rtamt.StlDiscreteTimeSpecification()
    names = sorted(parse(formula).signals)
    for name in names:
        spec.declare_var(name, "float")
    spec.set_sampling_period(dt, "s", 0.1)
    spec.spec = formula
    spec.parse()
    dataset = {"time": list(columns["t"])} | {name: list(columns[name]) for name in names}
    return spec.evaluate(dataset)[0][1]


# ---- the default set -------------------------------------------------------------------------------------


def test_default_set_loads_and_knows_its_signals_and_tags() -> None:
    requirements = rq.load_requirements(DEFAULT_SET)
    rq.check_against(requirements, SIGNALS, TAGS)
    ids = [r.id for r in requirements]
    assert len(ids) == len(set(ids)) >= 11
    kinds = {type(r.check) for r in requirements}
    assert kinds == {rq.MetricCheck, rq.TemporalCheck, rq.DurationCheck}
    assert all(r.rationale and r.text for r in requirements)


def degraded(trace: Trace) -> Trace:
    """The same landing with every temporal default requirement violated: oscillating divergence, roll moment
    and thrust outside the limits, roll overshoot past the slope, roll engaged high up."""
    t, columns = trace.t, dict(trace.columns)
    columns["div_L"] = columns["div_L"] + 0.1 * np.sin(3.0 * t)
    columns["u1"] = columns["u1"] - 3.0 * np.exp(-((t - 4.0) ** 2))
    columns["u2"] = 2.0 * columns["u2"]
    columns["phi_deg"] = columns["phi_deg"] + 15.0 * np.exp(-((t - 12.0) ** 2))
    columns["roll_engaged"] = (t >= 3.0).astype(float)
    return Trace(columns, trace.events, trace.metrics, trace.scenario)


@pytest.mark.parametrize("trace", [landing_trace(), degraded(landing_trace())], ids=["nominal", "degraded"])
def test_default_temporal_margins_match_rtamt_on_their_windows(trace: Trace) -> None:
    temporal = [r for r in rq.load_requirements(DEFAULT_SET) if isinstance(r.check, rq.TemporalCheck)]
    assert temporal
    for requirement in temporal:
        check = requirement.check
        start = None if check.start == "start" else trace.events[check.start]
        end = None if check.end == "end" else trace.events[check.end]
        window = trace.window(start, end)
        verdict = rq.evaluate(requirement, trace, "synthetic")
        expected = rtamt_at_start(check.formula.text, window.columns, 0.05)
        assert verdict.margin == pytest.approx(expected, abs=1e-12), requirement.id
        assert verdict.passed == (expected >= 0)


def test_default_set_is_vectorised_on_a_long_trace() -> None:
    """Every check twice on 5000- and 20,000-sample traces: no Python loop over the samples (one would add at
    least one Python call per sample; counted, not timed)."""
    requirements = rq.load_requirements(DEFAULT_SET) * 2

    def calls(n: int) -> int:
        trace = landing_trace(n=n, dt=0.004)
        return python_calls(lambda: [rq.evaluate(r, trace, "long") for r in requirements])

    assert calls(20_000) - calls(5000) < (20_000 - 5000) / 100


# ---- duration checks and required signals ---------------------------------------------------------------

DURATION = 'unit = "N.m"\ncondition = "abs(u2_demand) <= 0.21"\nmax_violation_s = 0.5\n'


def brute_force_margin(robustness: np.ndarray, dt: float, max_violation_s: float) -> float:
    """The largest shift d of the condition's limit for which the samples with robustness below d total at most
    ``max_violation_s``: tried at every distinct value (independent of the monitor's order statistic)."""
    best = -np.inf
    for d in np.unique(robustness):
        if np.count_nonzero(robustness < d) * dt <= max_violation_s + 1e-12:
            best = max(best, d)
    return float(best)


def test_duration_check_counts_the_samples_where_the_condition_fails(tmp_path: Path) -> None:
    trace = landing_trace()
    requirement = load_one(tmp_path, COMMON.replace('unit = "m/s"\n', "") + DURATION)
    verdict = rq.evaluate(requirement, trace, "s1")
    u2, dt = trace.columns["u2_demand"], 0.05
    violated_s = np.count_nonzero(np.abs(u2) > 0.21) * dt  # computed here, independently of the monitor
    assert violated_s > 0.5 and not verdict.passed
    robustness = 0.21 - np.abs(u2)
    assert verdict.margin == pytest.approx(brute_force_margin(robustness, dt, 0.5), abs=1e-15) and verdict.margin < 0
    assert verdict.unit == "N.m" and verdict.t_worst_s == pytest.approx(trace.t[robustness == verdict.margin][0])
    assert "time where not (abs(u2_demand) <= 0.21) <= 0.5 s" in requirement.check_summary


def test_duration_check_passes_a_short_excursion_and_windows_it(tmp_path: Path) -> None:
    trace = landing_trace()
    body = COMMON.replace('unit = "m/s"\n', "") + DURATION.replace("0.5\n", "5.0\n") + 'to = "roll_engaged"\n'
    verdict = rq.evaluate(load_one(tmp_path, body), trace, "s1")
    t, u2 = trace.t, trace.columns["u2_demand"]
    inside = t <= 10.0 + 1e-12
    assert np.count_nonzero(np.abs(u2[inside]) > 0.21) * 0.05 <= 5.0  # within its allowance: it passes
    expected = brute_force_margin(0.21 - np.abs(u2[inside]), 0.05, 5.0)
    assert verdict.passed and verdict.margin == pytest.approx(expected, abs=1e-15) and verdict.margin > 0


@pytest.mark.parametrize("seed", range(20))
def test_duration_margin_is_the_brute_force_shift_and_its_sign_is_the_time_rule(tmp_path: Path, seed: int) -> None:
    """Random traces of random lengths, steps and allowances: the margin equals the brute-force largest shift, and
    it is >= 0 exactly when the condition fails for at most the allowance in total (the check's definition)."""
    rng = np.random.default_rng(seed)
    n, dt = int(rng.integers(20, 400)), float(rng.choice([0.01, 0.02, 0.05]))
    allowance = float(rng.uniform(0.0, 0.6) * n * dt)
    body = COMMON + f'condition = "x <= 1"\nmax_violation_s = {allowance!r}\n'
    requirement = load_one(tmp_path, body)
    x = rng.normal(0.8, 0.3, n)
    trace = Trace({"t": np.arange(n) * dt, "x": x}, {"end": (n - 1) * dt}, {}, {"id": "random"})
    verdict = rq.evaluate(requirement, trace, "r")
    assert verdict.margin == pytest.approx(brute_force_margin(1.0 - x, dt, allowance), abs=1e-15)
    assert verdict.passed == (np.count_nonzero(x > 1.0) * dt <= allowance + 1e-12)


def test_duration_margin_moves_continuously_as_the_demand_nears_its_limit(tmp_path: Path) -> None:
    """LND-ACT-001 on a thrust demand 6 N + a sin: as a grows the margin [N] falls smoothly through 0 (under the
    old rule it was the allowance, 0.5 s, at every a until the first excursion: one value for a search)."""
    (act,) = [r for r in rq.load_requirements(DEFAULT_SET) if r.id == "LND-ACT-001"]
    t = np.arange(2000) * 0.01
    margins = []
    for a in np.linspace(0.0, 4.0, 81):
        trace = Trace({"t": t, "u1_demand": 6.0 + a * np.sin(t)}, {"end": float(t[-1])}, {}, {"id": "sweep"})
        margins.append(rq.evaluate(act, trace, "sweep").margin)
    steps = np.diff(margins)
    assert margins[0] == pytest.approx(2.4) and margins[-1] < 0.0 < margins[40]
    assert (steps < 0).all() and np.abs(steps).max() < 0.06  # strictly falling, no jump (0.05 in a per step)


def test_duration_check_on_a_window_no_longer_than_its_allowance_is_not_evaluable(tmp_path: Path) -> None:
    """A run of 0.3 s cannot spend more than 0.5 s in violation: the check could not fail, so it does not pass."""
    trace = landing_trace().window(None, 0.25)  # 6 samples of 0.05 s: 0.3 s counted
    requirement = load_one(tmp_path, COMMON.replace('unit = "m/s"\n', "") + DURATION)
    verdict = rq.evaluate(requirement, trace, "s1")
    assert not verdict.passed and verdict.margin is None and verdict.severity == "must"
    assert verdict.reason == ("window [0.000, 0.250] s counts 0.3 s, not more than the 0.5 s allowed: the check "
                              "cannot fail there")  # fmt: skip
    assert rq.evaluate(requirement, landing_trace().window(None, 0.5), "s1").margin is not None  # 0.55 s counted


def test_controller_signals_are_what_only_a_controller_provides() -> None:
    by_id = {r.id: r for r in rq.load_requirements(DEFAULT_SET)}
    assert by_id["LND-ATT-002"].controller_signals == {"roll_engaged"}  # formula h * roll_engaged
    assert by_id["LND-ACT-001"].controller_signals == frozenset()  # u1_demand is a standard (derived) column
    assert by_id["LND-TD-001"].controller_signals == frozenset()


def test_a_missing_controller_signal_makes_the_verdict_unverifiable() -> None:
    trace = landing_trace()
    del trace.columns["roll_engaged"]
    trace = Trace(trace.columns, trace.events, trace.metrics, {"id": "x", "controller": {"name": "mine:Hover"}})
    (requirement,) = [r for r in rq.load_requirements(DEFAULT_SET) if r.id == "LND-ATT-002"]
    verdict = rq.evaluate(requirement, trace, "x")
    assert verdict.unverifiable and not verdict.passed and verdict.margin is None
    assert verdict.reason == "controller mine:Hover has no signal roll_engaged"


# ---- verdicts ------------------------------------------------------------------------------------------


def test_metric_margin_reason_and_time(tmp_path: Path) -> None:
    verdict = rq.evaluate(load_one(tmp_path, COMMON + METRIC), landing_trace(), "s1")
    assert not verdict.passed
    assert verdict.margin == pytest.approx(0.5 - 0.62)
    assert verdict.reason == "vz_touchdown = -0.62 m/s, limit |vz_touchdown| <= 0.5 m/s"
    assert verdict.t_worst_s == 14.0
    assert (verdict.requirement_id, verdict.scenario_id, verdict.severity) == ("LND-X-001", "s1", "must")


@pytest.mark.parametrize(
    ("op", "threshold", "margin"),
    [("<=", 0.0, 0.3), (">=", -0.5, 0.2), ("abs<=", 0.25, -0.05)],
    ids=["le", "ge", "abs-le"],
)
def test_metric_ops(tmp_path: Path, op: str, threshold: float, margin: float) -> None:
    body = COMMON + f'metric = "y_drift"\nop = "{op}"\nthreshold = {threshold}\n'  # y_drift = -0.3
    verdict = rq.evaluate(load_one(tmp_path, body), landing_trace(), "s1")
    assert verdict.margin == pytest.approx(margin)
    assert verdict.passed == (margin >= 0)


def test_metric_of_missing_event_fails_with_reason(tmp_path: Path) -> None:
    trace = landing_trace()
    trace.events["touchdown"] = None
    trace.metrics["vz_touchdown"] = None
    verdict = rq.evaluate(load_one(tmp_path, COMMON + METRIC), trace, "s1")
    assert (verdict.passed, verdict.margin) == (False, None)
    assert verdict.reason == "vz_touchdown undefined, no touchdown: event never happened"


@pytest.mark.parametrize(
    ("window", "events", "reason"),
    [
        ('from = "roll_engaged"', {"roll_engaged": None}, "no roll_engaged: event never happened"),
        ('to = "touchdown"', {"touchdown": None}, "no touchdown: event never happened"),
        ('from = "touchdown"\nto = "roll_engaged"', {}, "empty window from touchdown to roll_engaged"),
    ],
    ids=["missing-start", "missing-end", "empty"],
)
def test_temporal_window_without_samples_fails(tmp_path: Path, window: str, events: dict, reason: str) -> None:
    trace = landing_trace()
    trace.events.update(events)
    requirement = load_one(tmp_path, COMMON + f'formula = "always (u1 >= 0)"\n{window}\n')
    verdict = rq.evaluate(requirement, trace, "s1")
    assert (verdict.passed, verdict.margin, verdict.reason) == (False, None, reason)


def test_formula_bounds_beyond_the_window_fail_instead_of_passing(tmp_path: Path) -> None:
    requirement = load_one(tmp_path, COMMON + 'formula = "always[20:30] (u1 >= 0)"\n')
    verdict = rq.evaluate(requirement, landing_trace(), "s1")  # a 15 s trace: +inf robustness
    assert (verdict.passed, verdict.margin) == (False, None)
    assert "no sample inside the formula's time bounds" in verdict.reason


def test_division_by_zero_is_named_as_such(tmp_path: Path) -> None:
    requirement = load_one(tmp_path, COMMON + 'formula = "always (u1 / 0 <= 1)"\n')
    verdict = rq.evaluate(requirement, landing_trace(), "s1")  # u1 > 0: u1 / 0 = +inf, robustness -inf
    assert (verdict.passed, verdict.margin) == (False, None)
    assert verdict.reason.startswith("robustness -inf (division by zero at t = 0.000 s) in window")


def test_an_empty_formula_names_the_field_once(tmp_path: Path) -> None:
    with pytest.raises(SpecError) as caught:
        load_one(tmp_path, COMMON + 'formula = " "\n')
    message = str(caught.value)
    assert message == f"{tmp_path / 'spec.toml'} [LND-X-001]: formula: must be a non-empty string (got ' ')"


def test_event_window_margin_is_robustness_at_window_start(tmp_path: Path) -> None:
    body = COMMON + 'formula = "always (phi_deg <= 21)"\nfrom = "roll_engaged"\nto = "touchdown"\n'
    trace = landing_trace()
    verdict = rq.evaluate(load_one(tmp_path, body), trace, "s1")
    t, phi = trace.t, trace.columns["phi_deg"]
    inside = (t >= 10.0 - 1e-9) & (t <= 14.0 + 1e-9)
    assert verdict.margin == pytest.approx(21.0 - phi[inside].max())
    assert verdict.t_worst_s == pytest.approx(t[inside][np.argmax(phi[inside])])
    assert verdict.passed == (verdict.margin >= 0)


def test_non_finite_signal_fails(tmp_path: Path) -> None:
    trace = landing_trace()
    trace.columns["u1"][40] = np.nan
    verdict = rq.evaluate(load_one(tmp_path, COMMON + 'formula = "always (u1 >= 0)"\n'), trace, "s1")
    assert (verdict.passed, verdict.margin, verdict.t_worst_s) == (False, None, pytest.approx(2.0))
    assert verdict.reason.startswith("non-finite u1 at t = 2.000 s")


def test_signal_missing_from_trace_is_unverifiable_naming_it(tmp_path: Path) -> None:
    """A non-standard signal the trace lacks is the controller's to provide: the verdict says so, no crash
    (a typo is caught before any run by check_against: test_unknown_signal_and_tag_against_the_run)."""
    requirement = load_one(tmp_path, COMMON + 'formula = "always (vzz <= 1)"\n')
    verdict = rq.evaluate(requirement, landing_trace(), "s1")
    assert verdict.unverifiable and not verdict.passed and "has no signal vzz" in verdict.reason


def test_applicable_and_evaluate_all(tmp_path: Path) -> None:
    path = tmp_path / "spec.toml"
    sloped = COMMON.replace('["all"]', '["sloped", "noise"]')
    path.write_text(f"[LND-A-001]\n{COMMON}{METRIC}\n[LND-B-001]\n{sloped}{METRIC}")
    every, only_sloped = rq.load_requirements(path)
    assert rq.applicable(every, []) and rq.applicable(only_sloped, ["paper", "noise"])
    assert not rq.applicable(only_sloped, ["horizontal"])
    verdicts = rq.evaluate_all([every, only_sloped], landing_trace(), "s1", ["horizontal"])
    assert [v.requirement_id for v in verdicts] == ["LND-A-001"]


# ---- spec errors ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("body", "message"),
    [
        (COMMON + METRIC + "threshold = 1\n", r"TOML syntax error"),
        (COMMON.replace('rationale = "r"\n', "") + METRIC, r"\[LND-X-001\]: missing field 'rationale'"),
        (COMMON + METRIC + 'owner = "me"\n', r"\[LND-X-001\]: unknown field 'owner'"),
        (COMMON.replace('"must"', '"may"') + METRIC, r"\[LND-X-001\]: severity: must be one of must, should"),
        (COMMON + 'formula = "always (u1 >= )"\n', r"\[LND-X-001\]: formula 'always \(u1 >= \)': expected"),
        (COMMON, r"\[LND-X-001\]: needs exactly one of 'formula'"),
        (COMMON + METRIC + 'formula = "u1 >= 0"\n', r"needs exactly one of 'formula'"),
        (COMMON + METRIC + 'from = "start"\n', r"field 'from' belongs to temporal checks"),
        (COMMON + 'formula = "u1 >= 0"\nop = "<="\n', r"field 'op' belongs to metric checks"),
        (COMMON + 'formula = "u1 >= 0"\nfrom = "landing"\n', r"from: must be one of start, "),
        (
            COMMON + METRIC.replace("vz_touchdown", "vz_touchdwn"),
            r"metric: unknown metric 'vz_touchdwn' \(did you mean",
        ),
        (COMMON + METRIC.replace('"abs<="', '"<"'), r"op: must be one of <=, >=, abs<="),
        (COMMON + METRIC.replace("0.5", '"0.5"'), r"threshold: must be a finite number"),
        (COMMON.replace('["all"]', "[]") + METRIC, r"applies_to: must be a non-empty list"),
        (COMMON.replace('"t"', "3") + METRIC, r"title: must be a non-empty string \(got 3\)"),
        (COMMON + METRIC + 'excludes = "beyond-envelope"\n', r"excludes: must be a list of scenario tags"),
        (COMMON + METRIC + 'excludes = ["all"]\n', r"excludes: must be a list of scenario tags"),
    ],
    ids=[
        "toml-syntax",
        "missing-field",
        "unknown-field",
        "bad-severity",
        "malformed-formula",
        "no-check",
        "two-checks",
        "window-on-metric",
        "op-on-formula",
        "bad-event",
        "unknown-metric",
        "bad-op",
        "bad-threshold",
        "empty-tags",
        "bad-type",
        "excludes-not-a-list",
        "excludes-all",
    ],
)
def test_spec_errors_name_file_and_id(tmp_path: Path, body: str, message: str) -> None:
    with pytest.raises(SpecError, match=rf"^{re.escape(str(tmp_path / 'spec.toml'))}.*{message}"):
        load_one(tmp_path, body)


def test_bad_id_and_non_table_entries(tmp_path: Path) -> None:
    with pytest.raises(SpecError, match=r"\[lnd-1\]: ID must be upper-case words joined by '-'"):
        load_one(tmp_path, COMMON + METRIC, req_id="lnd-1")
    path = tmp_path / "top.toml"
    path.write_text('version = "1"\n')
    with pytest.raises(SpecError, match=r"top.toml \[version\]: expected a requirement table, got a str"):
        rq.load_requirements(path)


def test_duplicate_id_across_files(tmp_path: Path) -> None:
    for name in ("a.toml", "b.toml"):
        (tmp_path / name).write_text(f"[LND-X-001]\n{COMMON}{METRIC}")
    with pytest.raises(SpecError, match=r"b.toml \[LND-X-001\]: duplicate ID \(first defined in .*a.toml\)"):
        rq.load_requirements(tmp_path)


def test_missing_file_and_empty_directory(tmp_path: Path) -> None:
    with pytest.raises(SpecError, match=r"nope.toml: file not found"):
        rq.load_requirements(tmp_path / "nope.toml")
    with pytest.raises(SpecError, match=r"no \*.toml requirement files"):
        rq.load_requirements(tmp_path)


def test_unknown_signal_and_tag_against_the_run(tmp_path: Path) -> None:
    requirement = load_one(tmp_path, COMMON + 'formula = "always (abs(vZZ) <= 1)"\n')
    expected = r"spec.toml \[LND-X-001\]: unknown signal 'vZZ' in formula 'always \(abs\(vZZ\) <= 1\)'"
    with pytest.raises(SpecError, match=expected + r" at position 12 \(did you mean 'vZ'\?\)"):
        rq.check_against([requirement], SIGNALS, TAGS)
    tagged = load_one(tmp_path, COMMON.replace('["all"]', '["slopped"]') + METRIC)
    with pytest.raises(SpecError, match=r"\[LND-X-001\]: unknown tag 'slopped' in applies_to \(did you mean"):
        rq.check_against([tagged], SIGNALS, TAGS)


def test_excludes_wins_over_applies_to_and_its_tags_are_checked(tmp_path: Path) -> None:
    requirement = load_one(tmp_path, COMMON + METRIC + 'excludes = ["beyond-envelope", "lunar"]\n')
    assert rq.applicable(requirement, ["sloped"]) and not rq.applicable(requirement, ["sloped", "beyond-envelope"])
    assert not rq.applicable(requirement, ("lunar",))
    rq.check_against([requirement], SIGNALS, TAGS | {"lunar"})
    with pytest.raises(SpecError, match=r"\[LND-X-001\]: unknown tag 'lunar' in excludes$"):
        rq.check_against([requirement], SIGNALS, TAGS)


def test_a_window_from_the_abort_needs_the_controllers_abort_signal(tmp_path: Path) -> None:
    requirement = load_one(tmp_path, COMMON + 'formula = "always (h >= 1)"\nfrom = "abort"\n')
    trace = landing_trace()  # aborts at 12 s, touches down at 14 s
    verdict = rq.evaluate(requirement, trace, "s")
    h_after = trace.columns["h"][trace.t >= 12.0]
    assert verdict.margin == pytest.approx(h_after.min() - 1.0) and not verdict.passed  # it comes down below 1 m
    del trace.columns["abort"]
    assert rq.evaluate(requirement, trace, "s").unverifiable  # a controller with no abort signal: never passed


def test_check_summary_states_the_formal_check_in_one_line(tmp_path):
    spec = tmp_path / "r.toml"
    spec.write_text(
        "[M-1]\ntitle='t'\ntext='t'\nrationale='r'\nseverity='must'\napplies_to=['all']\nunit='m/s'\n"
        "metric='vz_touchdown'\nop='abs<='\nthreshold=0.5\n"
        "[T-1]\ntitle='t'\ntext='t'\nrationale='r'\nseverity='should'\napplies_to=['all']\nunit='N'\n"
        "formula='always (u1 <= 8)'\nfrom='roll_engaged'\nto='touchdown'\n"
    )
    metric, temporal = rq.load_requirements(spec)
    assert metric.check_summary == "|vz_touchdown| <= 0.5"
    assert temporal.check_summary == "always (u1 <= 8) on [roll_engaged, touchdown]"


def test_checked_signals_and_threshold_scale_walk_a_3000_term_chain_without_recursion(tmp_path: Path) -> None:
    from slopeland.verification.monitors.checked import checked_signals, threshold_scale

    chain = " and ".join(f"(u1 <= {k})" for k in range(3000))
    requirement = load_one(tmp_path, COMMON + f'formula = "{chain}"\n')
    (signal,) = checked_signals(requirement)  # one signal, its limit from the last comparison
    assert (signal.label, signal.signals, signal.lower, signal.upper) == ("u1", ("u1",), None, 2999.0)
    assert threshold_scale(requirement) == 2999.0


def test_the_builtin_load_order_names_every_shipped_spec() -> None:
    from slopeland.verification.monitors.sources import BUILTIN_FILES, requirement_files

    assert sorted(BUILTIN_FILES) == sorted(p.name for p in DEFAULT_SET.glob("*.toml"))
    assert [p.name for p in requirement_files(rq.BUILTIN)] == list(BUILTIN_FILES)  # the landing set first


def test_every_builtin_requirement_names_the_signal_its_overlay_plots() -> None:
    """A failed requirement gets an overlay plot of its checked signal in the report (16 failed requirements on the
    default set, 16 plots; LND-TRK-001's RMSE and LND-FP-001's height at the descent's end once had none)."""
    from slopeland.verification.monitors.checked import checked_signals

    missing = [r.id for r in rq.load_requirements(rq.BUILTIN) if not checked_signals(r)]
    assert missing == []
    by_id = {r.id: checked_signals(r)[0] for r in rq.load_requirements(rq.BUILTIN)}
    assert (by_id["LND-TRK-001"].label, by_id["LND-TRK-001"].window) == ("track_error", ("start", "descent_end"))
    assert (by_id["LND-FP-001"].label, by_id["LND-FP-001"].upper, by_id["LND-FP-001"].at) == ("h", 2.0, "descent_end")
