"""``slopeland paper``: fly the seed paper's experiments and set our numbers beside the published ones.

Flies the experiments (:mod:`.runs`), then writes into the output folder: ``paper.md`` (referencing the
figures beside it), ``paper.html`` (the same as one self-contained page, figures inline) and ``paper.json``
(Tables 1 and 2 ours vs paper, the Fig. 4 drifts, the paper's claims with holds / does not hold and the numbers
that decide them, requirement verdicts per landing), the figures ``fig2_horizontal.png``, ``fig3_slopes.png``,
``fig4_trajectories.png``, and ``traces/<scenario>.parquet``. Tables: :mod:`.tables`; claims: :mod:`.claims`;
figures: :mod:`.figures`; published numbers and experiment ids: :mod:`.reference`.
"""

from __future__ import annotations

import json
import shlex
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..engine import owned_run
from ..executors import Interrupted
from ..options import Options
from ..outdir import write_text
from ..reports.manifest import OutputFolder
from .claims import evaluate_claims
from .reference import FIGURES
from .runs import PaperRuns, run_paper
from .tables import fig4_rows, markdown_report, table1_rows, table2_rows

__all__ = ["PaperOptions", "paper_command", "paper_report", "write_paper_html"]


def paper_report(runs: PaperRuns) -> dict[str, Any]:
    """Everything ``paper.json`` holds: tables, Fig. 4 drifts, claims, requirement failures per landing."""
    return {
        "table1": table1_rows(runs),
        "table2": table2_rows(runs),
        "fig4_drift_off": fig4_rows(runs),
        "claims": [c.to_dict() for c in evaluate_claims(runs)],
        "failed_requirements": {sid: runs.failed_requirements(sid) for sid in runs.results},
        "errors": {sid: r.error for sid, r in runs.results.items() if r.error},
    }


def write_paper_html(path: Path, markdown_text: str, figures: Sequence[Path]) -> Path:
    """``paper.md`` as one self-contained page: Python-Markdown (tables), each of ``figures`` (the PNGs beside
    ``path`` it references by name) inlined as a data URI."""
    import markdown

    from ..reports.page import data_uri, page

    body = markdown.markdown(markdown_text, extensions=["tables"], output_format="html")
    for figure in figures:
        body = body.replace(f'src="{figure.name}"', f'src="{data_uri(figure)}"')
    return write_text(path, page("slopeland paper reproduction", [body]))


PAPER_FILES = ("paper.md", "paper.html", "paper.json", *FIGURES)
"""The files ``slopeland paper`` writes beside ``traces/``."""


@dataclass(frozen=True, kw_only=True)
class PaperOptions(Options):
    """What ``slopeland paper`` was asked to do: the shared options (plant, mapping, ``--out``, ``--overwrite``)."""


def paper_command(opts: PaperOptions, fmu_path: Path, argv: list[str]) -> int:
    """Run the reproduction, write paper.md / paper.json / figures into ``--out``, print the tables."""
    wall0 = time.perf_counter()
    out = opts.out or Path("out/paper")
    return owned_run(out, shlex.join(argv), lambda folder: _reproduce(folder, fmu_path, opts.map_path, wall0),
                     _stopped, overwrite=opts.overwrite)  # fmt: skip


def _reproduce(folder: OutputFolder, fmu_path: Path, map_path: Path | None, wall0: float) -> int:
    from .figures import write_figures

    out = folder.root
    runs = run_paper(fmu_path, out, map_path=map_path, claim=lambda traces: folder.claim([*PAPER_FILES, *traces]))
    report = paper_report(runs)
    figures = write_figures(runs, out)
    markdown = markdown_report(report, [p.name for p in figures])
    write_text(out / "paper.md", markdown)
    write_paper_html(out / "paper.html", markdown, figures)
    report["figures"] = [p.name for p in figures]
    report["timings_s"] = {"runs_wall": runs.wall_s, "total_wall": time.perf_counter() - wall0}
    report["fmu"] = str(fmu_path)
    write_text(out / "paper.json", json.dumps(report, indent=2) + "\n")
    folder.record([*PAPER_FILES, *(out / "traces" / f"{sid}.parquet" for sid in runs.results)])
    print(markdown)
    print(
        f"wall {time.perf_counter() - wall0:.1f} s ({len(runs.results)} landings in {runs.wall_s:.1f} s); "
        f"wrote {out / 'paper.md'}, {out / 'paper.html'}, {out / 'paper.json'}, {', '.join(p.name for p in figures)}"
    )
    return 1 if report["errors"] else 0


def _stopped(folder: OutputFolder, exc: Interrupted) -> int:
    """An interrupt: the traces already written are recorded as this run's (the tables need every experiment)."""
    import sys

    folder.record(sorted((folder.root / "traces").glob("*.parquet")) if (folder.root / "traces").is_dir() else [])
    print(f"slopeland: interrupted ({exc.signal_name}); the finished landings' traces are in {folder.root}/traces",
          file=sys.stderr)  # fmt: skip
    return exc.exit_code
