"""The falsification store (``manifest.json`` + append-only ``results.jsonl``), the folder lock, interrupts.

The store is the campaign store (:class:`~slopeland.verification.campaign.store.CampaignStore`: each record
one line, flushed as written, a half-written last line cut off on resume) with its own manifest format
(:data:`MANIFEST_FORMAT`) and records keyed by ``(search, n)``: the search's name and the candidate's 1-based
position in the search's ask order. A resume refuses a folder whose manifest differs in any of
:data:`MUST_MATCH`; the budget is not among them (it may grow).

:func:`folder_lock` and :func:`interrupts` are minimal local stand-ins (an advisory ``flock`` on
``<out>/.lock``; SIGTERM raised as :class:`Interrupted`): each is one call at the top of the command, to be
swapped for the shared output-folder helpers.
"""

from __future__ import annotations

import contextlib
import fcntl
import signal
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from slopeland.errors import ConfigError
from slopeland.verification.campaign.store import CampaignStore

__all__ = ["MANIFEST_FORMAT", "MUST_MATCH", "FalsifyStore", "Interrupted", "folder_lock", "interrupts", "record_key"]

MANIFEST_FORMAT = "slopeland-falsify/1"
MUST_MATCH = ("format", "spec_identity", "requirement_ids", "requirements_sha256", "combined", "optimizer",
              "seed", "noise_seed", "objective_version", "fmu_sha256", "map_sha256")  # fmt: skip


def record_key(record: Mapping[str, Any]) -> tuple[str, int]:
    """A falsification record's key: (search name, position in the search's ask order)."""
    return str(record["search"]), int(record["n"])


class FalsifyStore(CampaignStore):
    """``manifest.json`` and ``results.jsonl`` of one ``slopeland falsify`` output folder."""

    kind = "falsification"
    manifest_name = "manifest.json"
    manifest_format = MANIFEST_FORMAT
    must_match = MUST_MATCH
    key = staticmethod(record_key)


@contextlib.contextmanager
def folder_lock(out: Path) -> Iterator[None]:
    """Hold an exclusive advisory lock on ``out`` (created if needed); refuse when another process holds it."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / ".lock"
    with open(path, "a+b") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ConfigError(f"{out}: another slopeland process writes to this folder ({path} is locked)") from None
        yield


class Interrupted(Exception):
    """SIGINT or SIGTERM arrived; ``exit_code`` is 128 + the signal number."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.exit_code = 128 + signum


@contextlib.contextmanager
def interrupts() -> Iterator[None]:
    """Within the block, SIGINT and SIGTERM raise :class:`Interrupted` (exit code 130 / 143)."""

    def raise_interrupted(signum: int, _frame: object) -> None:
        raise Interrupted(signum)

    previous = {s: signal.signal(s, raise_interrupted) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
