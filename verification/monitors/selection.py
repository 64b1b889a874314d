"""Which (requirement, scenario) pairs to verify: ``--only REQ-ID,..``, ``--tags TAG,..`` and ``-k EXPR``.

``-k`` works like pytest's: an expression of words joined by ``and``, ``or``, ``not`` and parentheses, where a
word matches a scenario whose id contains it (case-insensitive), e.g. ``-k "slope20 and not pid"``. It is
parsed by a small recursive-descent evaluator (never ``eval``). ``--only`` keeps the named requirements,
``--tags`` the scenarios carrying any of the tags. Unknown requirement ids and tags, a malformed expression,
and a selection that leaves no applicable pair are bad input (:class:`~slopeland.errors.ConfigError`).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, TypeVar

from slopeland.errors import ConfigError

from ..validation import did_you_mean

if TYPE_CHECKING:
    from .requirements import Requirement

__all__ = ["Selection", "keyword_matcher", "split_list"]

_TOKEN = re.compile(r"\s*(\(|\)|[^\s()]+)")
_KEYWORDS = ("and", "or", "not")
S = TypeVar("S")


def split_list(values: Iterable[str] | None, flag: str | None = None) -> tuple[str, ...]:
    """Comma-separated (and repeated) option values as one tuple, blanks dropped: ``["a,b", "c"]`` -> (a, b, c).

    With ``flag``, an option given that names nothing (``--only ''``) is bad input, never "everything"."""
    values = None if values is None else list(values)
    items = tuple(item.strip() for value in values or () for item in value.split(",") if item.strip())
    if flag is not None and values is not None and not items:
        raise ConfigError(f"{flag}: names nothing (got {', '.join(map(repr, values))}); leave it out to keep all")
    return items


def keyword_matcher(expression: str) -> Callable[[str], bool]:
    """A predicate on scenario ids for a ``-k`` expression; raises ConfigError naming the problem and position."""
    tokens = [(m.group(1), m.start(1)) for m in _TOKEN.finditer(expression)]
    parser = _Parser(expression, tokens)
    tree = parser.expression()
    if parser.i < len(tokens):
        raise parser.fail(f"unexpected '{tokens[parser.i][0]}'")
    return lambda scenario_id: tree(scenario_id.lower())


class _Parser:
    """expression := and_expr ('or' and_expr)*; and_expr := not_expr ('and' not_expr)*;
    not_expr := 'not' not_expr | '(' expression ')' | word."""

    def __init__(self, text: str, tokens: list[tuple[str, int]]) -> None:
        self.text, self.tokens, self.i = text, tokens, 0

    def fail(self, message: str) -> ConfigError:
        where = f"position {self.tokens[self.i][1]}" if self.i < len(self.tokens) else "the end"
        return ConfigError(f"-k '{self.text}': {message} at {where}")

    def peek(self) -> str | None:
        return self.tokens[self.i][0] if self.i < len(self.tokens) else None

    def expression(self) -> Callable[[str], bool]:
        terms = [self.conjunction()]
        while self.peek() == "or":
            self.i += 1
            terms.append(self.conjunction())
        return terms[0] if len(terms) == 1 else lambda x: any(term(x) for term in terms)

    def conjunction(self) -> Callable[[str], bool]:
        terms = [self.negation()]
        while self.peek() == "and":
            self.i += 1
            terms.append(self.negation())
        return terms[0] if len(terms) == 1 else lambda x: all(term(x) for term in terms)

    def negation(self) -> Callable[[str], bool]:
        token = self.peek()
        if token == "not":
            self.i += 1
            inner = self.negation()
            return lambda x: not inner(x)
        if token == "(":
            self.i += 1
            inner = self.expression()
            if self.peek() != ")":
                raise self.fail("expected ')'")
            self.i += 1
            return inner
        if token is None or token in (")", *_KEYWORDS):
            raise self.fail(f"expected a word, got '{token}'" if token else "expected a word")
        self.i += 1
        word = token.lower()
        return lambda x: word in x


@dataclass(frozen=True)
class Selection:
    """What ``slopeland verify`` was asked to keep; empty fields keep everything."""

    only: tuple[str, ...] = ()
    tags: tuple[str, ...] = ()
    keyword: str | None = None

    def requirements(self, requirements: Sequence[Requirement]) -> list[Requirement]:
        """The requirements named by ``only`` (all without it), in spec order; unknown ids are bad input."""
        known = {r.id for r in requirements}
        for rid in self.only:
            if rid not in known:
                raise ConfigError(f"--only: unknown requirement '{rid}'{did_you_mean(rid, known)}")
        return [r for r in requirements if not self.only or r.id in self.only]

    def scenarios(self, scenarios: Sequence[S], tags_of: Callable[[S], Iterable[str]],
                  id_of: Callable[[S], str]) -> list[S]:  # fmt: skip
        """The scenarios with any of ``tags`` whose id matches ``keyword``; unknown tags are bad input."""
        known = {tag for s in scenarios for tag in tags_of(s)}
        for tag in self.tags:
            if tag not in known:
                raise ConfigError(f"--tags: no scenario has tag '{tag}'{did_you_mean(tag, known)}")
        match = keyword_matcher(self.keyword) if self.keyword is not None else None
        return [s for s in scenarios if (not self.tags or set(self.tags) & set(tags_of(s)))
                and (match is None or match(id_of(s)))]  # fmt: skip
