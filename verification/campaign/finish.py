"""The end of ``slopeland campaign``: ``summary.json`` and ``campaign.html`` (:func:`write_summary`) and the
terminal summary (:func:`summary_text`: pass rates with Wilson intervals, errors, the worst case's replay, and the
timing line itemising the sweep, the re-simulation, the plots and the reports)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from .prepare import Prepared

__all__ = ["kept_files", "summary_text", "timing_line", "write_summary"]


def write_summary(prep: Prepared, executor: Mapping[str, Any], summary: dict[str, Any], provenance: dict[str, Any],
                  flown: int, *, report_link: str | None) -> list[str]:  # fmt: skip
    """``campaign.html`` and ``summary.json``; ``executor``: its name and number of workers. The names written."""
    from ..jsondata import dumps
    from ..outdir import write_text
    from .report import write_campaign_html

    images = summary.pop("images")
    meta = {"name": prep.spec.name, "description": prep.spec.description, "executor": executor["name"],
            "workers": executor["workers"], "partial": summary.get("partial_reason")}  # fmt: skip
    write_campaign_html(prep.out / "campaign.html", summary, meta, images, report_link, kept_files(prep))
    sweep_s = prep.timings_s.get("sweep", 0.0)
    doc = {
        "campaign": prep.manifest,
        "executor": {**executor, "time_limit_s": prep.checked.timeout_s},
        "timings_s": prep.timings_s,
        "throughput_landings_per_s": flown / sweep_s if sweep_s > 0 and flown else None,
        "plant_warnings": list(prep.checked.plant.warnings),
        **summary,
        "provenance": provenance,
    }
    write_text(prep.out / "summary.json", dumps(doc, indent=2) + "\n")
    return ["campaign.html", "summary.json"]


def kept_files(prep: Prepared) -> dict[int, dict[str, str]]:
    """Draw index -> {"plot", "recording", "trace": path relative to the campaign folder} of each re-simulated
    landing, the files that exist (the worst-case rows link them)."""
    out: dict[int, dict[str, str]] = {}
    for k in prep.kept:
        sid = prep.spec.scenario_id(k)
        plot = prep.plot_names.get(sid)
        candidates = {"plot": f"report/{plot}" if plot else None, "recording": f"report/recordings/{sid}.rrd",
                      "trace": f"report/traces/{sid}.parquet"}  # fmt: skip
        out[k] = {kind: rel for kind, rel in candidates.items() if rel and (prep.out / rel).is_file()}
    return out


def timing_line(timings_s: Mapping[str, float]) -> str:
    """``wall T s: sweep A s, re-simulation B s, plots C s, reports D s`` (what the campaign spent where)."""
    stages = (("sweep", "sweep"), ("resimulation", "re-simulation"), ("plots", "plots"), ("reports", "reports"))
    parts = [f"{label} {timings_s.get(key, 0.0):.1f} s" for key, label in stages]
    return f"wall {timings_s.get('total', 0.0):.1f} s: " + ", ".join(parts)


def summary_text(summary: Mapping[str, Any], sweep_s: float, flown: int, executor: Mapping[str, Any]) -> str:
    rate = f"{flown / sweep_s:.1f} landings/s" if sweep_s > 0 and flown else "nothing to fly"
    lines = [
        f"\n{summary['scenarios']} scenarios ({summary['completed']} completed, {summary['errored']} errored); "
        f"sweep {sweep_s:.1f} s on {executor['workers']} {executor['name']} worker(s), {rate}",
        f"{'requirement':<14} {'sev':<6} {'passed':>11} {'rate':>7}  {'Wilson 95 %':<17} {'n/e':>5}  "
        "worst (index, margin)",
    ]
    for row in summary["requirements"]:
        lo, hi = row["wilson95"]
        rate_s = "n/a" if row["pass_rate"] is None else f"{100 * row['pass_rate']:.1f}%"
        worst = row["worst"][0] if row["worst"] else None
        worst_s = "" if worst is None else f"#{worst['index']} {_margin_text(worst['margin'], row['unit'])}"
        lines.append(
            f"{row['id']:<14} {row['severity']:<6} {row['passed']:>5}/{row['scenarios']:<5} {rate_s:>7}  "
            f"[{100 * lo:5.1f}, {100 * hi:5.1f}] %  {row['not_evaluable']:>5}  {worst_s}"
        )
    for name, group in summary.get("groups", {}).items():
        lo, hi = group["wilson95"]
        rate_s = "n/a" if group["pass_rate"] is None else f"{100 * group['pass_rate']:.1f} %"  # none flown yet
        lines.append(f"jointly, all of {name}: {group['passed']}/{group['scenarios']} "
                     f"({rate_s}, Wilson 95 % [{100 * lo:.1f}, {100 * hi:.1f}] %; "
                     "errored and not evaluable count as failures)")  # fmt: skip
    lines.append("n/e = failed, not evaluable (no margin: e.g. no touchdown); worst = docs/campaigns.md's order")
    if summary["errors"]:
        lines.append("errored: " + ", ".join(f"{k} {n}" for k, n in summary["error_kinds"].items()))
        first = summary["errors"][0]
        lines.append(f"  e.g. #{first['index']}: {first['error'][:160]}")
    if summary.get("resimulation_mismatches"):
        lines.append(f"WARNING: re-simulation differs from the sweep for {summary['resimulation_mismatches']}")
    worst_case = _worst_case(summary)
    if worst_case is not None:
        row, w = worst_case
        lines.append(f"replay the worst case ({row['id']}, {row['severity']}, {_margin_text(w['margin'], row['unit'])}"
                     f"): {w['replay']}")  # fmt: skip
    return "\n".join(lines)


def _margin_text(margin: float | None, unit: str) -> str:
    return "not evaluable" if margin is None else f"{margin:+.4g} {unit}".rstrip()


def _worst_case(summary: Mapping[str, Any]) -> tuple[Mapping[str, Any], Mapping[str, Any]] | None:
    """The worst failing case of a must requirement (else of any requirement, else the worst margin overall)."""
    from ..monitors.ranking import worst_first_key

    candidates = [(row, row["worst"][0]) for row in summary["requirements"] if row["worst"]]
    for pool in ([c for c in candidates if c[0]["severity"] == "must" and not c[1]["passed"]],
                 [c for c in candidates if not c[1]["passed"]], candidates):  # fmt: skip
        if pool:
            return min(pool, key=lambda c: worst_first_key(c[1]["margin"], c[1].get("end_s"), c[1]["index"]))
    return None
