"""The command lines that fly one landing of a run again, alone: the replay commands of the reports.

Both are built from the run's :class:`~slopeland.verification.engine.inputs.RunInputs` (its plant words and
requirement sources), so a replay names the same plant, mapping and requirements as the run it replays.
"""

from __future__ import annotations

import shlex
from collections.abc import Sequence
from pathlib import Path

from ..monitors.requirements import BUILTIN
from .inputs import RunInputs

__all__ = ["campaign_replay", "verify_replays"]


def campaign_replay(spec_path: str | Path, index: int, inputs: RunInputs) -> str:
    """The command that flies scenario ``index`` of the campaign again, alone (with the run's plant words)."""
    words = ["slopeland", "run", "--campaign", str(Path(spec_path).resolve()), "--index", str(index)]
    return shlex.join(words + inputs.plant_words)


def verify_replays(scenario_path: str | Path, inputs: RunInputs, only: Sequence[str], every: Sequence[str],
                   selected: Sequence[str]) -> dict[str, str]:  # fmt: skip
    """Per selected scenario id, the ``slopeland verify`` command that flies it alone: ``-k`` matching exactly its
    id among ``every`` id of the set (an id no ``-k`` word can name alone has none)."""
    words = ["slopeland", "verify", "--scenarios", str(Path(scenario_path).resolve())]
    for source in inputs.requirements:
        words += ["--requirements", source if source == BUILTIN else str(Path(source).resolve())]
    words += inputs.plant_words + (["--only", ",".join(only)] if only else [])
    commands = {}
    for sid in selected:
        if any(ch.isspace() or ch in "()" for ch in sid) or sid.lower() in ("and", "or", "not"):
            continue  # no -k word can name it alone
        others = [o for o in every if o != sid and sid.lower() in o.lower()]
        commands[sid] = shlex.join([*words, "-k", " and not ".join([sid, *others]), "--out", f"out/replay/{sid}"])
    return commands
