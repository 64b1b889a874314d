"""Append-only campaign results on disk: ``campaign.json`` (what the campaign is) and ``results.jsonl``.

Each finished scenario is one JSON line, written and flushed to the operating system as soon as it arrives, so
a campaign killed at any moment (SIGKILL included) loses nothing already finished; lines are also fsync'd at
least every ``fsync_interval_s`` and on close, which bounds what a power cut can lose. On ``--resume`` the file is
read back: a half-written last line (no newline, or not valid JSON) is cut off, the indices present are done,
and a repeated index keeps one record (the first complete one), so nothing is run twice or skipped; the repeats
are reported (:attr:`CampaignStore.duplicates`) and the file is rewritten (atomically) with one record per index.

Which records a resume runs again: a record marked ``"retry": true`` (its worker was killed from outside, by the
out-of-memory killer or another process: it says nothing about the scenario) always; with ``retry_errors`` every
errored record (time limits, crashes such as SIGSEGV/SIGABRT, FMI errors), which otherwise stay recorded.
The folder is owned by one campaign at a time (the command holds
:func:`~slopeland.verification.outdir.owned_folder` around the store).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Hashable, Mapping
from pathlib import Path
from typing import Any

from slopeland.errors import ConfigError

__all__ = ["MANIFEST_FORMAT", "CampaignStore", "read_records", "scan_records"]

MANIFEST_FORMAT = "slopeland-campaign/1"
_MUST_MATCH = ("format", "spec_identity", "fmu_sha256", "map_sha256", "requirements_sha256")
"""Manifest fields a resumed campaign must share with the one on disk."""


def _keeps(old: Mapping[str, Any], new: Mapping[str, Any]) -> bool:
    """True when ``old`` stays the record of its index though ``new`` repeats it (a retried record yields)."""
    return not old.get("retry") or bool(new.get("retry"))


def record_index(record: Mapping[str, Any]) -> int:
    """A campaign record's key: its scenario index."""
    return int(record["index"])


def scan_records(path: str | Path, *, repair: bool = False,
                 key: Callable[[Mapping[str, Any]], Hashable] = record_index,
                 kind: str = "campaign") -> tuple[dict[Any, dict[str, Any]], list[Any]]:  # fmt: skip
    """(records by ``key``, keys that appear more than once) of a results file of ``kind`` records (default:
    campaign records by scenario index); ``repair`` truncates a half-written last line off the file. A repeated
    key keeps its first record, unless that one is marked ``retry`` and a later one is not."""
    path = Path(path)
    if not path.exists():
        return {}, []
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from None
    end = data.rfind(b"\n") + 1  # after the last newline: a line cut off mid-write (it is dropped)
    records: dict[Any, dict[str, Any]] = {}
    repeated: set[Any] = set()
    for number, line in enumerate(data[:end].split(b"\n")[:-1], start=1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
            index = key(record)
        except (ValueError, KeyError, TypeError) as exc:
            raise ConfigError(f"{path}: line {number}: not a {kind} record ({exc})") from None
        if index in records:
            repeated.add(index)
            if _keeps(records[index], record):
                continue
        records[index] = record
    if repair and end < len(data):
        with open(path, "r+b") as f:
            f.truncate(end)
    return records, sorted(repeated)


def read_records(path: str | Path, *, repair: bool = False,
                 key: Callable[[Mapping[str, Any]], Hashable] = record_index,
                 kind: str = "campaign") -> dict[Any, dict[str, Any]]:  # fmt: skip
    """The records of a results file by ``key`` (see :func:`scan_records`)."""
    return scan_records(path, repair=repair, key=key, kind=kind)[0]


def _line(record: Mapping[str, Any]) -> bytes:
    return json.dumps(record, allow_nan=False, separators=(",", ":")).encode("utf-8") + b"\n"


def _rewrite(path: Path, records: Mapping[Any, Mapping[str, Any]]) -> None:
    """Replace the results file by ``records`` (key order), atomically and durably."""
    tmp = path.with_suffix(".jsonl.tmp")
    with open(tmp, "wb") as f:
        f.writelines(_line(records[k]) for k in sorted(records))
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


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
        self.duplicates: list[Any] = []
        """Keys that appeared more than once in the file a resume read (one record of each was kept)."""
        self.retried: list[Any] = []
        """Keys a resume runs again (killed from outside, or errored with ``retry_errors``)."""

    def _resume(self, manifest: Mapping[str, Any], retry_errors: bool) -> dict[Any, dict[str, Any]]:
        """The records a resume keeps (the manifests agree); the file is rewritten when it changes."""
        from slopeland.verification.validation import read_text

        try:
            old = json.loads(read_text(self.manifest_path, kind=f"{self.kind} manifest"))
        except ValueError as exc:
            raise ConfigError(f"{self.manifest_path}: not a {self.kind} manifest ({exc})") from None
        for key in self.must_match:
            if old.get(key) != manifest.get(key):
                raise ConfigError(
                    f"{self.manifest_path}: cannot resume: {key} differs from this {self.kind}'s "
                    f"({old.get(key)!r} on disk, {manifest.get(key)!r} now); use another --out"
                )
        records, self.duplicates = scan_records(self.results_path, repair=True, key=self.key, kind=self.kind)
        self.retried = sorted(
            k for k, r in records.items() if r.get("retry") or (retry_errors and r.get("error") is not None)
        )
        kept = {k: r for k, r in records.items() if k not in set(self.retried)}
        if self.duplicates or self.retried:
            _rewrite(self.results_path, kept)
        return kept

    def open(self, manifest: Mapping[str, Any], resume: bool, retry_errors: bool = False) -> dict[Any, dict[str, Any]]:
        """Start or resume; return the records already on disk (empty for a fresh campaign).

        A fresh start refuses a folder that already holds results; a resume refuses one whose manifest
        describes another campaign (spec, FMU, mapping or requirements differ).
        """
        self.out_dir.mkdir(parents=True, exist_ok=True)
        manifest = {"format": self.manifest_format, **manifest}
        has_results = self.results_path.exists() and self.results_path.stat().st_size > 0
        records: dict[Any, dict[str, Any]] = {}
        if resume and self.manifest_path.exists():
            records = self._resume(manifest, retry_errors)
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
        self._file.write(_line(record))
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
        """Every record on disk by key (one per key, see :func:`scan_records`)."""
        return read_records(self.results_path, key=self.key, kind=self.kind)
