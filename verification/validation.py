"""The one validation helper every loader uses: read a TOML file, reject unknown keys, check typed values.

Every message names where the value came from (file, table, key) and what was wrong, in one line::

    scenario.toml: plant.m: must be in (0, inf) (got 0)

:func:`read_toml` and :func:`read_json` are the single reading path for input files: a regular file only
(not a directory, FIFO or device; checked on the open descriptor, which never blocks), at most
:data:`MAX_INPUT_BYTES` (results documents and stores :data:`MAX_RESULTS_BYTES`), UTF-8 text, arrays and tables
nested at most :data:`MAX_NESTING_DEPTH` deep (checked on the text before parsing), TOML with the line of a
syntax error, JSON without NaN/Infinity. :class:`~slopeland.fields.Fields` (the one value checker, shared with
the controller settings) checks the values of one table; its error class is chosen by the caller
(``ConfigError`` for scenarios, mappings and campaign specs, ``SpecError`` for requirement specs).
"""

from __future__ import annotations

import json
import os
import re
import stat
from pathlib import Path
from typing import Any

from slopeland.errors import ConfigError, SlopelandError
from slopeland.fields import Fields, did_you_mean, interval_text, is_number

__all__ = ["MAX_INPUT_BYTES", "MAX_NESTING_DEPTH", "MAX_RESULTS_BYTES", "Fields", "did_you_mean", "env_limit",
           "interval_text", "is_number", "parse_json", "read_bytes", "read_json", "read_text", "read_toml"]  # fmt: skip

MAX_INPUT_BYTES = 4 * 1024 * 1024
"""Largest input text file read (4 MiB; override with ``SLOPELAND_MAX_INPUT_BYTES``)."""


def env_limit(name: str, default: int) -> int:
    """A size limit: the environment variable ``name`` (a positive integer) if set, else ``default``.

    Every limit of docs/security.md is read through here, when it is checked (not at import).
    """
    value = os.environ.get(name, "").strip()
    if not value:
        return default
    if not value.isdigit() or int(value) < 1:
        raise ConfigError(f"{name}: must be a positive integer (got {value!r})")
    return int(value)


MAX_RESULTS_BYTES = 1024**3
"""Largest results document or store read back (1 GiB; ``SLOPELAND_MAX_RESULTS_BYTES``): ``results.json`` and
``summary.json`` given to ``compare`` / ``--against``, a campaign's or falsification's ``results.jsonl``."""
MAX_NESTING_DEPTH = 64
"""Deepest nesting of arrays and tables (objects) in a TOML or JSON input (``SLOPELAND_MAX_NESTING_DEPTH``);
checked on the text, before a parser that recurses sees it."""
INPUT_LIMIT = ("SLOPELAND_MAX_INPUT_BYTES", MAX_INPUT_BYTES)
RESULTS_LIMIT = ("SLOPELAND_MAX_RESULTS_BYTES", MAX_RESULTS_BYTES)

_BASIC = r'"[^"\\\n]*+(?:\\.[^"\\\n]*+)*+"'
_TOML_KEY = rf"(?>[A-Za-z0-9_-]++|{_BASIC}|'[^'\n]*+')"
_TOML_SKIP = re.compile(
    rf"(?P<keys>{_TOML_KEY}(?:[ \t]*+\.[ \t]*+{_TOML_KEY})++)|[A-Za-z0-9_-]++"
    r'|"""(?:[^"\\]++|\\.|"(?!""))*+"""' + r"|'''(?:[^']++|'(?!''))*+'''"
    rf"|{_BASIC}|'[^'\n]*+'|#[^\n]*+|[\[\]{{}}]"
)
"""TOML dotted keys (a level per part), strings and comments (skipped) and brackets (counted); every part
matched atomically (linear time on any input)."""


def regular_file(path: Path, error: type[SlopelandError] = ConfigError, kind: str = "file", *,
                 directory: str = "expected a file", role: str = "read as input") -> os.stat_result:  # fmt: skip
    """The ``os.stat`` of an input that must be a regular file (a directory, FIFO, socket or device is refused,
    before anything opens it); ``error`` names the file (a ``kind``) and the problem, ``directory`` says what
    to give instead of a directory, ``role`` what such a file cannot be."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise error(f"{path}: {kind} not found") from None
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror}") from None
    _check_kind(st, path, error, directory, role)
    return st


def _check_kind(st: os.stat_result, path: Path, error: type[SlopelandError], directory: str, role: str) -> None:
    if stat.S_ISDIR(st.st_mode):
        raise error(f"{path}: is a directory, {directory}")
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{path}: not a regular file (a FIFO, socket or device cannot be {role})")


def read_bytes(path: str | Path, error: type[SlopelandError] = ConfigError, kind: str = "file",
               limit: tuple[str, int] = INPUT_LIMIT) -> bytes:  # fmt: skip
    """The bytes of a regular file of at most ``limit`` (environment variable, default) bytes, checked on the
    open descriptor (never blocks on a FIFO, never reads a device or a file past the limit)."""
    path = Path(path)
    size_limit = env_limit(*limit)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except FileNotFoundError:
        raise error(f"{path}: {kind} not found") from None
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror}") from None
    try:
        st = os.fstat(fd)
        _check_kind(st, path, error, "expected a file", "read as input")
        if st.st_size > size_limit:
            raise error(f"{path}: {st.st_size} bytes, larger than the {size_limit}-byte input limit ({limit[0]})")
        data = _read_at_most(fd, size_limit + 1)
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror}") from None
    finally:
        os.close(fd)
    if len(data) > size_limit:
        raise error(f"{path}: larger than the {size_limit}-byte input limit ({limit[0]})")
    return data


def _read_at_most(fd: int, size: int) -> bytes:
    chunks, left = [], size
    while left > 0:
        chunk = os.read(fd, min(left, 1 << 20))
        if not chunk:
            break
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


def read_text(path: str | Path, error: type[SlopelandError] = ConfigError, kind: str = "file",
              limit: tuple[str, int] = INPUT_LIMIT) -> str:  # fmt: skip
    """The UTF-8 text of a regular file of bounded size (:func:`read_bytes`); ``error`` names the file (a
    ``kind``) and the problem."""
    data = read_bytes(path, error, kind, limit)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})") from None


def _nesting_error(where: str, limit: int, line: int | None = None) -> str:
    at = f" line {line}:" if line is not None else ""
    return f"{where}:{at} nested deeper than {limit} levels of arrays and tables (SLOPELAND_MAX_NESTING_DEPTH)"


def _nesting_limit() -> int:
    return env_limit("SLOPELAND_MAX_NESTING_DEPTH", MAX_NESTING_DEPTH)


def check_toml_nesting(text: str, where: str, error: type[SlopelandError]) -> None:
    """Raise ``error`` when arrays, tables or dotted keys in TOML ``text`` nest deeper than
    :data:`MAX_NESTING_DEPTH` (before a parser that recurses, and builds a key per level, sees it)."""
    limit = _nesting_limit()
    depth = 0
    for match in _TOML_SKIP.finditer(text):
        token = match.group()
        if token in "[{":
            depth += 1
        elif token in "]}":
            depth -= 1
            continue
        levels = depth + (token.count(".") + 1 if match.lastgroup == "keys" else 0)  # (dots in quotes count too)
        if levels > limit:
            raise error(_nesting_error(where, limit, text.count("\n", 0, match.start()) + 1))


def check_depth(value: Any, where: str, error: type[SlopelandError]) -> None:
    """Raise ``error`` when the lists and dicts of ``value`` nest deeper than :data:`MAX_NESTING_DEPTH` (an
    explicit stack: no recursion)."""
    limit = _nesting_limit()
    stack = [(value, 0)]
    while stack:
        item, depth = stack.pop()
        children = item.values() if isinstance(item, dict) else item if isinstance(item, list) else ()
        for child in children:
            if isinstance(child, dict | list):
                if depth + 1 >= limit:
                    raise error(_nesting_error(where, limit))
                stack.append((child, depth + 1))


def read_toml(path: str | Path, error: type[SlopelandError] = ConfigError, kind: str = "file") -> dict[str, Any]:
    """Parse a TOML input file read by :func:`read_text` (nesting bounded); a syntax error names its line."""
    import tomllib  # (a run from flags alone reads no TOML)

    text = read_text(path, error, kind)
    check_toml_nesting(text, str(path), error)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: TOML syntax error: {exc}") from None
    except RecursionError:
        raise error(f"{path}: arrays or tables nested too deeply") from None


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def parse_json(text: str, where: str, error: type[SlopelandError] = ConfigError) -> Any:
    """``json.loads`` (whose C parser stops at the recursion limit) bounded in nesting (:data:`MAX_NESTING_DEPTH`),
    NaN and Infinity refused; one error naming ``where``."""
    try:
        value = json.loads(text, parse_constant=_no_constant)
    except RecursionError:
        raise error(_nesting_error(where, _nesting_limit())) from None
    except ValueError as exc:
        raise error(f"{where}: not valid JSON ({exc})") from None
    check_depth(value, where, error)
    return value


def read_json(path: str | Path, error: type[SlopelandError] = ConfigError, kind: str = "file",
              limit: tuple[str, int] = INPUT_LIMIT) -> Any:  # fmt: skip
    """A JSON input file: :func:`read_text` (bounded size, regular file, UTF-8), then :func:`parse_json`."""
    return parse_json(read_text(path, error, kind, limit), str(path), error)
