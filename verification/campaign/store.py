"""Append-only campaign results on disk: ``campaign.json`` (what the campaign is) and ``results.jsonl``.

Each finished scenario is one JSON line, written and flushed to the operating system as soon as it arrives, so
a campaign killed at any moment (SIGKILL included) loses nothing already finished; lines are also fsync'd at
least every ``fsync_interval_s`` and on close, which bounds what a power cut can lose. On ``--resume`` the file is
read back: a half-written last line (no newline, or not valid JSON) is cut off, the indices present are done,
and a repeated index keeps its first record, so nothing is run twice or skipped.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Hashable, Mapping
from pathlib import Path
from typing import Any

from slopeland.errors import ConfigError

__all__ = ["MANIFEST_FORMAT", "CampaignStore", "read_records"]

MANIFEST_FORMAT = "slopeland-campaign/1"
_MUST_MATCH = ("format", "spec_identity", "fmu_sha256", "map_sha256", "requirements_sha256")
"""Manifest fields a resumed campaign must share with the one on disk."""


def record_index(record: Mapping[str, Any]) -> int:
    """A campaign record's key: its scenario index."""
    return int(record["index"])


def read_records(path: str | Path, *, repair: bool = False,
                 key: Callable[[Mapping[str, Any]], Hashable] = record_index,
                 kind: str = "campaign") -> dict[Any, dict[str, Any]]:  # fmt: skip
    """The records of a results file by ``key`` (default: the scenario index), first record of a key kept;
    ``repair`` truncates a half-written last line off the file."""
    path = Path(path)
    if not path.exists():
        return {}
    data = path.read_bytes()
    end = data.rfind(b"\n") + 1  # after the last newline: a line cut off mid-write (it is dropped)
    records: dict[Any, dict[str, Any]] = {}
    for number, line in enumerate(data[:end].split(b"\n")[:-1], start=1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
            index = key(record)
        except (ValueError, KeyError, TypeError) as exc:
            raise ConfigError(f"{path}: line {number}: not a {kind} record ({exc})") from None
        records.setdefault(index, record)
    if repair and end < len(data):
        with open(path, "r+b") as f:
            f.truncate(end)
    return records


class CampaignStore:
    """The output folder of one campaign: open (fresh or resumed), append records, close.

    The class attributes say what the folder holds (a subclass stores another kind of run the same way).
    """

    kind = "campaign"
    manifest_name = "campaign.json"
    manifest_format = MANIFEST_FORMAT
    must_match = _MUST_MATCH
    key = staticmethod(record_index)

    def __init__(self, out_dir: str | Path, fsync_interval_s: float = 1.0) -> None:
        self.out_dir = Path(out_dir)
        self.manifest_path = self.out_dir / self.manifest_name
        self.results_path = self.out_dir / "results.jsonl"
        self.fsync_interval_s = fsync_interval_s
        self._file = None
        self._last_sync = 0.0

    def open(self, manifest: Mapping[str, Any], resume: bool) -> dict[int, dict[str, Any]]:
        """Start or resume; return the records already on disk (empty for a fresh campaign).

        A fresh start refuses a folder that already holds results; a resume refuses one whose manifest
        describes another campaign (spec, FMU, mapping or requirements differ).
        """
        self.out_dir.mkdir(parents=True, exist_ok=True)
        manifest = {"format": self.manifest_format, **manifest}
        has_results = self.results_path.exists() and self.results_path.stat().st_size > 0
        records: dict[int, dict[str, Any]] = {}
        if resume and self.manifest_path.exists():
            old = json.loads(self.manifest_path.read_text(encoding="utf-8"))
            for key in self.must_match:
                if old.get(key) != manifest.get(key):
                    raise ConfigError(
                        f"{self.manifest_path}: cannot resume: {key} differs from this {self.kind}'s "
                        f"({old.get(key)!r} on disk, {manifest.get(key)!r} now); use another --out"
                    )
            records = read_records(self.results_path, repair=True, key=self.key, kind=self.kind)
        elif has_results and not resume:
            raise ConfigError(
                f"{self.out_dir}: already holds {self.kind} results; continue it with --resume or choose another --out"
            )
        elif resume and has_results:
            raise ConfigError(f"{self.out_dir}: results without {self.manifest_path.name}; cannot resume")
        tmp = self.manifest_path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n", encoding="utf-8")
        os.replace(tmp, self.manifest_path)
        self._file = open(self.results_path, "ab")  # noqa: SIM115 (held open across appends, closed in close())
        self._last_sync = time.monotonic()
        return records

    def append(self, record: Mapping[str, Any]) -> None:
        """Write one record as one line and hand it to the OS now (fsync at most every fsync_interval_s)."""
        if self._file is None:
            raise RuntimeError("CampaignStore.append before open")
        line = json.dumps(record, allow_nan=False, separators=(",", ":")).encode("utf-8") + b"\n"
        self._file.write(line)
        self._file.flush()
        now = time.monotonic()
        if now - self._last_sync >= self.fsync_interval_s:
            os.fsync(self._file.fileno())
            self._last_sync = now

    def close(self) -> None:
        if self._file is not None:
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
            self._file = None

    def records(self) -> dict[Any, dict[str, Any]]:
        """Every record on disk by key (first record wins)."""
        return read_records(self.results_path, key=self.key, kind=self.kind)
