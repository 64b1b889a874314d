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

import errno
import json
import os
import stat
import time
from collections.abc import Callable, Hashable, Mapping
from pathlib import Path
from typing import Any

from slopeland.errors import ConfigError

from ..validation import is_number

__all__ = ["MANIFEST_FORMAT", "CampaignStore", "check_campaign_record", "check_fields", "read_records", "scan_records"]

MANIFEST_FORMAT = "slopeland-campaign/1"
_MUST_MATCH = ("format", "spec_identity", "fmu_sha256", "map_sha256", "requirements_sha256", "only",
               "margins_version")  # fmt: skip
"""Manifest fields a resumed campaign must share with the one on disk (``only``: absent without ``--only``)."""


def _keeps(old: Mapping[str, Any], new: Mapping[str, Any]) -> bool:
    """True when ``old`` stays the record of its index though ``new`` repeats it (a retried record yields)."""
    return not old.get("retry") or bool(new.get("retry"))


def record_index(record: Mapping[str, Any]) -> int:
    """A campaign record's key: its scenario index (checked: :func:`check_campaign_record`)."""
    return record["index"]


def _number_or_none(value: Any) -> bool:
    return value is None or is_number(value)


def _strings_or_none(value: Any) -> bool:
    return value is None or isinstance(value, str)


def _table_or_none(value: Any) -> bool:
    return value is None or isinstance(value, dict)


def _index(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


Schema = Mapping[str, tuple[Callable[[Any], bool], str]]
"""Field -> (check, what it must be) of a stored record."""


def _string(value: Any) -> bool:
    return isinstance(value, str)


VERDICT_FIELDS: Schema = {
    "requirement_id": (_string, "a string"), "scenario_id": (_string, "a string"),
    "passed": (lambda v: isinstance(v, bool), "true or false"), "margin": (_number_or_none, "a number or null"),
    "unit": (_string, "a string"), "t_worst_s": (_number_or_none, "a number or null"),
    "reason": (_string, "a string"), "severity": (lambda v: v in ("must", "should"), "must or should"),
}  # fmt: skip
CAMPAIGN_FIELDS: Schema = {
    "index": (_index, "an integer >= 0"), "id": (_string, "a string"),
    "error": (_strings_or_none, "a string or null"), "metrics": (_table_or_none, "an object or null"),
    "events": (_table_or_none, "an object or null"), "verdicts": (lambda v: isinstance(v, list), "a list"),
}  # fmt: skip
OPTIONAL_FIELDS: Schema = {"retry": (lambda v: isinstance(v, bool), "true or false"),
                           "values": (lambda v: isinstance(v, dict), "an object"),
                           "unverifiable": (lambda v: isinstance(v, bool), "true or false")}  # fmt: skip


def check_fields(record: Any, schema: Schema, what: str = "") -> None:
    """Raise ValueError naming the first field of ``record`` missing from ``schema`` or of the wrong type."""
    if not isinstance(record, dict):
        raise ValueError(f"{what or 'the record'} is not an object")
    for name, (check, must_be) in schema.items():
        if name not in record:
            raise ValueError(f"{what}{name}: missing")
        if not check(record[name]):
            raise ValueError(f"{what}{name}: must be {must_be} (got {str(record[name])[:60]!r})")
    for name, (check, must_be) in OPTIONAL_FIELDS.items():
        if name in record and not check(record[name]):
            raise ValueError(f"{what}{name}: must be {must_be} (got {str(record[name])[:60]!r})")


def check_campaign_record(record: Any) -> None:
    """Raise ValueError unless ``record`` has every field of a campaign record, each of its type."""
    check_fields(record, CAMPAIGN_FIELDS)
    for i, verdict in enumerate(record["verdicts"]):
        check_fields(verdict, VERDICT_FIELDS, f"verdicts[{i}].")
        unknown = sorted(set(verdict) - set(VERDICT_FIELDS) - {"unverifiable"})
        if unknown:
            raise ValueError(f"verdicts[{i}].{unknown[0]}: unknown field")


def _lines(path: Path, kind: str) -> bytes:
    """The bytes of a results file (bounded: :data:`~slopeland.verification.validation.MAX_RESULTS_BYTES`)."""
    from ..validation import RESULTS_LIMIT, read_bytes

    if os.path.islink(path):
        raise ConfigError(f"{path}: is a symbolic link; slopeland does not read or write its store through links")
    return read_bytes(path, ConfigError, f"{kind} results", RESULTS_LIMIT)


def scan_records(path: str | Path, *, repair: bool = False,
                 key: Callable[[Mapping[str, Any]], Hashable] = record_index, kind: str = "campaign",
                 check: Callable[[Any], None] = check_campaign_record,
                 ) -> tuple[dict[Any, dict[str, Any]], list[Any]]:  # fmt: skip
    """(records by ``key``, keys that appear more than once) of a results file of ``kind`` records (default:
    campaign records by scenario index), each checked by ``check`` (a bad one names the file and line);
    ``repair`` truncates a half-written last line off the file. A repeated key keeps its first record, unless
    that one is marked ``retry`` and a later one is not."""
    from ..validation import parse_json

    path = Path(path)
    if not os.path.lexists(path):
        return {}, []
    data = _lines(path, kind)
    end = data.rfind(b"\n") + 1  # after the last newline: a line cut off mid-write (it is dropped)
    records: dict[Any, dict[str, Any]] = {}
    repeated: set[Any] = set()
    for number, line in enumerate(data[:end].split(b"\n")[:-1], start=1):
        if not line.strip():
            continue
        where = f"{path}: line {number}"
        try:
            record = parse_json(line.decode("utf-8"), where)
            check(record)
            index = key(record)
        except (ValueError, KeyError, TypeError) as exc:
            raise ConfigError(f"{where}: not a {kind} record ({str(exc).removeprefix(where + ': ')})") from None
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
                 key: Callable[[Mapping[str, Any]], Hashable] = record_index, kind: str = "campaign",
                 check: Callable[[Any], None] = check_campaign_record) -> dict[Any, dict[str, Any]]:  # fmt: skip
    """The records of a results file by ``key`` (see :func:`scan_records`)."""
    return scan_records(path, repair=repair, key=key, kind=kind, check=check)[0]


def _line(record: Mapping[str, Any]) -> bytes:
    return json.dumps(record, allow_nan=False, separators=(",", ":")).encode("utf-8") + b"\n"


def _rewrite(path: Path, records: Mapping[Any, Mapping[str, Any]]) -> None:
    """Replace the results file by ``records`` (key order), atomically and durably."""
    from ..outdir import replacing

    with replacing(path) as tmp, open(tmp, "wb") as f:
        f.writelines(_line(records[k]) for k in sorted(records))
        f.flush()
        os.fsync(f.fileno())


class CampaignStore:
    """The output folder of one campaign: open (fresh or resumed), append records, close.

    The class attributes say what the folder holds (a subclass stores another kind of run the same way).
    """

    kind = "campaign"
    manifest_name = "campaign.json"
    manifest_format = MANIFEST_FORMAT
    must_match = _MUST_MATCH
    key = staticmethod(record_index)
    check = staticmethod(check_campaign_record)

    def __init__(self, out_dir: str | Path, fsync_interval_s: float = 1.0) -> None:
        self.out_dir = Path(out_dir)
        self.manifest_path = self.out_dir / self.manifest_name
        self.results_path = self.out_dir / "results.jsonl"
        self.fsync_interval_s = fsync_interval_s
        self._fd: int | None = None
        self._last_sync = 0.0
        self.duplicates: list[Any] = []
        """Keys that appeared more than once in the file a resume read (one record of each was kept)."""
        self.retried: list[Any] = []
        """Keys a resume runs again (killed from outside, or errored with ``retry_errors``)."""

    def _resume(self, manifest: Mapping[str, Any], retry_errors: bool) -> dict[Any, dict[str, Any]]:
        """The records a resume keeps (the manifests agree); the file is rewritten when it changes."""
        old = self.stored_manifest()
        for key in self.must_match:
            if old.get(key) != manifest.get(key):
                raise ConfigError(
                    f"{self.manifest_path}: cannot resume: {key} differs from this {self.kind}'s "
                    f"({old.get(key)!r} on disk, {manifest.get(key)!r} now); use another --out"
                )
        records, self.duplicates = scan_records(self.results_path, repair=True, key=self.key, kind=self.kind,
                                                check=self.check)  # fmt: skip
        self.retried = sorted(
            k for k, r in records.items() if r.get("retry") or (retry_errors and r.get("error") is not None)
        )
        kept = {k: r for k, r in records.items() if k not in set(self.retried)}
        if self.duplicates or self.retried:
            _rewrite(self.results_path, kept)
        return kept

    @property
    def files(self) -> tuple[str, str]:
        """The store's files (names in the folder)."""
        return self.manifest_name, self.results_path.name

    def stored_manifest(self) -> dict[str, Any]:
        """The manifest on disk (ConfigError naming it when it is not one of this kind's)."""
        from ..validation import parse_json, read_text

        text = read_text(self.manifest_path, kind=f"{self.kind} manifest")
        try:
            old = parse_json(text, str(self.manifest_path))
        except ConfigError as exc:
            detail = str(exc).removeprefix(f"{self.manifest_path}: ")
            raise ConfigError(f"{self.manifest_path}: not a {self.kind} manifest ({detail})") from None
        if not isinstance(old, dict) or old.get("format") != self.manifest_format:
            found = old.get("format") if isinstance(old, dict) else None
            raise ConfigError(f"{self.manifest_path}: not a {self.kind} manifest (format {found!r})")
        return old

    def holds_own_manifest(self) -> bool:
        """True when the folder holds this kind's manifest (its store files are slopeland's)."""
        try:
            self.stored_manifest()
        except ConfigError:
            return False
        return True

    def open(self, manifest: Mapping[str, Any], resume: bool, retry_errors: bool = False) -> dict[Any, dict[str, Any]]:
        """Start or resume; return the records already on disk (empty for a fresh campaign).

        A fresh start refuses a folder that already holds results; a resume refuses one whose manifest
        describes another campaign (spec, FMU, mapping or requirements differ).
        """
        from ..outdir import write_text

        manifest = {"format": self.manifest_format, **manifest}
        has_results = os.path.lexists(self.results_path) and os.lstat(self.results_path).st_size > 0
        records: dict[Any, dict[str, Any]] = {}
        if resume and os.path.lexists(self.manifest_path):
            records = self._resume(manifest, retry_errors)
        elif has_results and not resume:
            raise ConfigError(
                f"{self.out_dir}: already holds {self.kind} results; continue it with --resume or choose another --out"
            )
        elif resume and has_results:
            raise ConfigError(f"{self.out_dir}: results without {self.manifest_path.name}; cannot resume")
        write_text(self.manifest_path, json.dumps(manifest, indent=2, sort_keys=True) + "\n")
        self._fd = self._open_results()
        self._last_sync = time.monotonic()
        return records

    def _open_results(self) -> int:
        """``results.jsonl`` opened for appending, never through a link (nor anything but a regular file)."""
        from ..outdir import write_error

        flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC | os.O_NONBLOCK
        try:
            fd = os.open(self.results_path, flags, 0o644)
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                raise ConfigError(
                    f"{self.results_path}: is a symbolic link; slopeland does not write through links"
                ) from None
            raise write_error(exc, self.out_dir) from None
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise ConfigError(f"{self.results_path}: not a regular file; remove it or choose another --out")
        return fd

    def append(self, record: Mapping[str, Any]) -> None:
        """Write one record as one line and hand it to the OS now (fsync at most every fsync_interval_s); a full
        disk is an :class:`~slopeland.errors.OutputError` naming the folder (the records before it are kept)."""
        from ..outdir import write_error

        if self._fd is None:
            raise RuntimeError("CampaignStore.append before open")
        data = _line(record)
        try:
            while data:
                data = data[os.write(self._fd, data) :]
            now = time.monotonic()
            if now - self._last_sync >= self.fsync_interval_s:
                os.fsync(self._fd)
                self._last_sync = now
        except OSError as exc:
            raise write_error(exc, self.out_dir) from None

    def close(self) -> None:
        """Hand every record to the disk (fsync) and close; idempotent."""
        fd, self._fd = self._fd, None
        if fd is not None:
            try:
                os.fsync(fd)
            except OSError:
                pass  # what could be written is written; the error, if any, was raised by append
            finally:
                os.close(fd)

    def records(self) -> dict[Any, dict[str, Any]]:
        """Every record on disk by key (one per key, see :func:`scan_records`)."""
        return read_records(self.results_path, key=self.key, kind=self.kind, check=self.check)
