"""Bounded discrete-time STL monitor in RTAMT's formula syntax: parse once, evaluate robustness with numpy.

Syntax (loosest binding first): ``implies`` < ``or`` < ``and`` < ``until[a:b]`` < prefix ``not``,
``always[a:b]``, ``eventually[a:b]`` < comparisons ``< <= > >= == !==`` < ``+ -`` < ``* /`` < unary ``-`` <
numbers, signal names, ``abs(...)``, parentheses. Bounds are seconds (optional unit ``s``/``ms``/``us``);
``always``/``eventually``/``until`` without bounds reach to the end of the trace. Comparisons take arithmetic
operands, logical and temporal operators take formulas. Strings RTAMT would read differently are
rejected: chained ``implies`` or ``until``, ``+`` after ``-`` and ``*`` after ``/`` in one chain (RTAMT
binds ``+`` tighter than ``-`` and ``*`` tighter than ``/``).

Quantitative semantics on the samples k = 0..n-1 (RTAMT's discrete-time offline monitor):
``x >= c`` -> x - c, ``x <= c`` -> c - x (strict forms alike), ``==`` -> -|x - c|, ``!==`` -> |x - c|;
``not`` negates, ``and``/``or`` are min/max, ``a implies b`` is max(-a, b); ``always[a:b] f`` at k is the
min of f over samples k+a..k+b, ``eventually`` the max, ``f until[a:b] g`` the max over j in k+a..k+b of
min(g[j], min f[k..j-1]). Windows are truncated at the end of the trace; an empty window gives +inf (always)
or -inf (eventually, until). Bounds must be whole multiples of the sample step. Input signals must be finite.

Size: a formula holds at most :data:`MAX_TERMS` terms (numbers and signal names), counted while it is read;
chains of one operator (``a and b and ...``, ``x + y + ...``) are built in a loop and evaluated over an
explicit post-order stack, so their length is bounded only by that; a number too large for a float is
refused (never read as infinity); nesting (parentheses,
``abs``, ``not``, ``always``, ``eventually``, unary minus inside one another) is limited to
:data:`MAX_NESTING` levels, beyond which the parse fails with a clear error (the recursive-descent parser uses
about 14 Python frames per level).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from slopeland.errors import SpecError

from ..validation import env_limit

__all__ = ["MAX_NESTING", "MAX_TERMS", "Evaluation", "Formula", "nodes", "parse", "quoted", "sample_step"]

MAX_NESTING = 50
"""Deepest nesting of parentheses, ``abs``, ``not``, ``always``, ``eventually`` and unary minus in a formula."""
MAX_TERMS = 10_000
"""Most terms (numbers and signal names) in one formula (``SLOPELAND_MAX_STL_TERMS``): every sub-formula keeps
its robustness over the trace while the formula is evaluated (8 bytes per sample each), so the count bounds
the time and memory one requirement costs a scenario."""


@dataclass(frozen=True)
class Bounds:
    """A time interval [lo_s, hi_s] relative to the current sample [s]."""

    lo_s: float
    hi_s: float


@dataclass(frozen=True)
class Const:
    value: float


@dataclass(frozen=True)
class Signal:
    name: str
    pos: int  # character offset in the formula text


@dataclass(frozen=True)
class Unary:
    op: str  # "-" | "abs"
    operand: Term


@dataclass(frozen=True)
class Arith:
    op: str  # "+" | "-" | "*" | "/"
    left: Term
    right: Term


@dataclass(frozen=True)
class Compare:
    op: str  # "<" | "<=" | ">" | ">=" | "==" | "!=="
    left: Term
    right: Term


@dataclass(frozen=True)
class Not:
    operand: Node


@dataclass(frozen=True)
class Logic:
    op: str  # "and" | "or" | "implies"
    left: Node
    right: Node


@dataclass(frozen=True)
class Temporal:
    op: str  # "always" | "eventually"
    operand: Node
    bounds: Bounds | None


@dataclass(frozen=True)
class Until:
    left: Node
    right: Node
    bounds: Bounds | None


Term = Const | Signal | Unary | Arith
Node = Compare | Not | Logic | Temporal | Until

_SPACE = re.compile(r"\s*")
_TOKEN = re.compile(
    r"\s*(?:(?P<num>(?:\d+\.\d*|\.\d+|\d+)(?:[eE][+-]?\d+)?)|(?P<name>[A-Za-z_]\w*)"
    r"|(?P<op>!==|==|<=|>=|!=|<|>|=|[-+*/()\[\]:,]))"
)
_UNITS_S = {"s": 1.0, "ms": 1e-3, "us": 1e-6}
_KEYWORDS = {"and", "or", "not", "implies", "always", "eventually", "until", "abs"}
_UNSUPPORTED = {"iff", "xor", "historically", "once", "since", "unless", "rise", "fall", "prev", "next"}
_UNSUPPORTED |= {"sqrt", "exp", "pow", "true", "false"}
_COMPARISONS = {"<", "<=", ">", ">=", "==", "!=="}
_MISSPELT = {"!=": "'!==' (RTAMT's not-equal)", "=": "'=='"}


def quoted(text: str, limit: int = 160) -> str:
    """``'text'`` for error messages, shortened in the middle past ``limit`` characters (positions still count
    in the full text)."""
    if len(text) > limit:
        text = f"{text[: limit // 2]} ... {text[-limit // 4 :]}"
    return f"'{text}'"


@dataclass(frozen=True)
class _Token:
    kind: str  # "num" | "name" | "op" | "end"
    text: str
    pos: int


class _Parser:
    """Recursive descent over the token list; one method per precedence level."""

    def __init__(self, text: str) -> None:
        self.text = text
        self.tokens = self._tokenize(text)
        self.i = 0
        self.depth = 0

    def nested(self, pos: int) -> None:
        """One level deeper (a parenthesis or prefix operator at ``pos``); raise past :data:`MAX_NESTING`."""
        self.depth += 1
        if self.depth > MAX_NESTING:
            raise self.fail(
                f"nested deeper than {MAX_NESTING} levels (parentheses, abs, not, always, eventually, unary minus)",
                pos,
            )

    def fail(self, message: str, pos: int) -> SpecError:
        where = "end of formula" if pos >= len(self.text) else f"position {pos}"
        return SpecError(f"formula {quoted(self.text)}: {message} at {where}")

    def _tokenize(self, text: str) -> list[_Token]:
        tokens, pos, terms = [], _SPACE.match(text).end(), 0
        limit = env_limit("SLOPELAND_MAX_STL_TERMS", MAX_TERMS)
        while pos < len(text):
            match = _TOKEN.match(text, pos)
            if match is None:
                raise self.fail(f"unexpected character '{text[pos]}'", pos)
            kind = match.lastgroup
            token = _Token(kind, match.group(kind), match.start(kind))
            if token.text in _MISSPELT:
                raise self.fail(f"unknown operator '{token.text}', write {_MISSPELT[token.text]}", token.pos)
            if token.text in _UNSUPPORTED:
                raise self.fail(f"operator '{token.text}' is not supported", token.pos)
            terms += kind == "num" or (kind == "name" and token.text not in _KEYWORDS)
            if terms > limit:
                raise self.fail(f"more than {limit} terms (numbers and signal names; SLOPELAND_MAX_STL_TERMS)",
                                token.pos)  # fmt: skip
            tokens.append(token)
            pos = _SPACE.match(text, match.end()).end()
        tokens.append(_Token("end", "", len(text)))
        return tokens

    @property
    def peek(self) -> _Token:
        return self.tokens[self.i]

    def take(self) -> _Token:
        token = self.tokens[self.i]
        self.i += 1
        return token

    def accept(self, *texts: str) -> _Token | None:
        return self.take() if self.peek.kind in ("op", "name") and self.peek.text in texts else None

    def expect(self, text: str) -> _Token:
        token = self.accept(text)
        if token is None:
            raise self.fail(f"expected '{text}', got {self.describe(self.peek)}", self.peek.pos)
        return token

    @staticmethod
    def describe(token: _Token) -> str:
        return "end of formula" if token.kind == "end" else f"'{token.text}'"

    def formula(self, node: Node | Term, pos: int) -> Node:
        if isinstance(node, Term):
            raise self.fail("expected a formula (e.g. 'x <= 1'), got an arithmetic expression", pos)
        return node

    def term(self, node: Node | Term, pos: int) -> Term:
        if not isinstance(node, Term):
            raise self.fail("expected an arithmetic expression, got a formula", pos)
        return node

    def parse(self) -> Node:
        pos = self.peek.pos
        node = self.formula(self.implies(), pos)
        if self.peek.kind != "end":
            raise self.fail(f"unexpected {self.describe(self.peek)}", self.peek.pos)
        return node

    def implies(self) -> Node | Term:
        pos = self.peek.pos
        left = self.disjunction()
        if self.accept("implies") is None:
            return left
        right_pos = self.peek.pos
        right = self.formula(self.disjunction(), right_pos)
        if self.peek.text == "implies":
            raise self.fail("chained 'implies' is ambiguous, add parentheses", self.peek.pos)
        return Logic("implies", self.formula(left, pos), right)

    def disjunction(self) -> Node | Term:
        return self.chain("or", self.conjunction)

    def conjunction(self) -> Node | Term:
        return self.chain("and", self.until)

    def chain(self, op: str, operand: Callable[[], Node | Term]) -> Node | Term:
        pos = self.peek.pos
        node = operand()
        while self.accept(op):
            right_pos = self.peek.pos
            node = Logic(op, self.formula(node, pos), self.formula(operand(), right_pos))
        return node

    def until(self) -> Node | Term:
        pos = self.peek.pos
        left = self.prefix()
        if self.accept("until") is None:
            return left
        bounds = self.bounds()
        right_pos = self.peek.pos
        right = self.formula(self.prefix(), right_pos)
        if self.peek.text == "until":
            raise self.fail("chained 'until' is ambiguous, add parentheses", self.peek.pos)
        return Until(self.formula(left, pos), right, bounds)

    def prefix(self) -> Node | Term:
        token = self.accept("not", "always", "eventually")
        if token is None:
            return self.comparison()
        self.nested(token.pos)
        bounds = None if token.text == "not" else self.bounds()
        pos = self.peek.pos
        operand = self.formula(self.prefix(), pos)
        self.depth -= 1
        return Not(operand) if token.text == "not" else Temporal(token.text, operand, bounds)

    def finite(self, token: _Token) -> float:
        """The number a literal stands for; one too large for a float (``1e999``) is refused, not taken as inf."""
        value = float(token.text)
        if not math.isfinite(value):
            raise self.fail(f"number {token.text} is too large (not a finite float)", token.pos)
        return value

    def bounds(self) -> Bounds | None:
        start = self.accept("[")
        if start is None:
            return None
        lo = self.bound()
        if self.accept(":", ",") is None:
            raise self.fail(f"expected ':' in the time bounds, got {self.describe(self.peek)}", self.peek.pos)
        hi = self.bound()
        self.expect("]")
        if hi < lo:
            raise self.fail(f"empty time bounds [{lo:g}:{hi:g}]", start.pos)
        return Bounds(lo, hi)

    def bound(self) -> float:
        token = self.take()
        if token.kind != "num":
            raise self.fail(f"expected a time bound in seconds, got {self.describe(token)}", token.pos)
        scale = _UNITS_S[self.take().text] if self.peek.text in _UNITS_S else 1.0
        return self.finite(token) * scale

    def comparison(self) -> Node | Term:
        pos = self.peek.pos
        left = self.additive()
        if self.peek.kind != "op" or self.peek.text not in _COMPARISONS:
            return left
        op = self.take().text
        right_pos = self.peek.pos
        right = self.term(self.additive(), right_pos)
        return Compare(op, self.term(left, pos), right)

    def additive(self) -> Node | Term:
        return self.arith_chain(("+", "-"), self.multiplicative)

    def multiplicative(self) -> Node | Term:
        return self.arith_chain(("*", "/"), self.unary)

    def arith_chain(self, ops: tuple[str, str], operand: Callable[[], Node | Term]) -> Node | Term:
        """Left-associative chain of ops; ops[0] after ops[1] is rejected (RTAMT would read it otherwise)."""
        pos = self.peek.pos
        node = operand()
        seen_second = False
        while (token := self.accept(*ops)) is not None:
            if token.text == ops[0] and seen_second:
                message = f"'{ops[0]}' after '{ops[1]}' is ambiguous (RTAMT binds '{ops[0]}' tighter)"
                raise self.fail(f"{message}, add parentheses", token.pos)
            seen_second = seen_second or token.text == ops[1]
            right_pos = self.peek.pos
            node = Arith(token.text, self.term(node, pos), self.term(operand(), right_pos))
        return node

    def unary(self) -> Node | Term:
        token = self.accept("-")
        if token is None:
            return self.primary()
        self.nested(token.pos)
        pos = self.peek.pos
        operand = self.term(self.unary(), pos)
        self.depth -= 1
        return Const(-operand.value) if isinstance(operand, Const) else Unary("-", operand)  # -0.4 is a number

    def primary(self) -> Node | Term:
        token = self.take()
        if token.kind == "num":
            return Const(self.finite(token))
        if token.text == "(":
            self.nested(token.pos)
            node = self.implies()
            self.expect(")")
            self.depth -= 1
            return node
        if token.text == "abs":
            self.nested(token.pos)
            self.expect("(")
            pos = self.peek.pos
            node = Unary("abs", self.term(self.implies(), pos))
            self.expect(")")
            self.depth -= 1
            return node
        if token.kind == "name" and token.text not in _KEYWORDS:
            return Signal(token.text, token.pos)
        raise self.fail(f"expected a number, signal name or '(', got {self.describe(token)}", token.pos)


def _children(node: Node | Term) -> tuple[Node | Term, ...]:
    match node:
        case Unary() | Not() | Temporal():
            return (node.operand,)
        case Arith() | Compare() | Logic() | Until():
            return (node.left, node.right)
    return ()


def nodes(root: Node | Term) -> list[Node | Term]:
    """Every node of the tree under ``root``, children before parents and left before right (an explicit stack:
    no recursion limit)."""
    order: list[Node | Term] = []
    stack: list[tuple[Node | Term, bool]] = [(root, False)]
    while stack:
        node, expanded = stack.pop()
        if expanded:
            order.append(node)
        else:
            stack.append((node, True))
            stack.extend((child, False) for child in reversed(_children(node)))
    return order


def _signal_positions(root: Node | Term) -> dict[str, int]:
    found: dict[str, int] = {}
    for node in nodes(root):
        if isinstance(node, Signal):
            found[node.name] = min(found.get(node.name, node.pos), node.pos)
    return found


@dataclass(frozen=True)
class Formula:
    """A parsed STL formula: its text, AST root and the signals it reads (name -> first character offset)."""

    text: str
    root: Node = field(compare=False, repr=False)  # the text decides it (and a deep tree must not be walked)
    signals: dict[str, int] = field(compare=False, hash=False)

    def evaluate(self, columns: Mapping[str, np.ndarray], dt_s: float | None = None) -> Evaluation:
        """Robustness over the samples of ``columns`` (with ``t``); ``dt_s`` defaults to the step of ``t``."""
        t = np.asarray(columns["t"], dtype=float)
        return Evaluation(self, columns, t, sample_step(t) if dt_s is None else dt_s)


def parse(text: str) -> Formula:
    """Parse ``text``; raises :class:`SpecError` naming the formula and the position of the problem."""
    root = _Parser(text).parse()
    return Formula(text, root, _signal_positions(root))


def sample_step(t: np.ndarray) -> float | None:
    """The uniform step of the time column [s] (None for fewer than two samples)."""
    if len(t) < 2:
        return None
    steps = np.diff(t)
    dt = float(t[-1] - t[0]) / (len(t) - 1)
    if not np.allclose(steps, dt, rtol=1e-6, atol=0.0):
        span = f"{steps.min():.6g} to {steps.max():.6g} s"
        raise ValueError(f"time column is not uniformly sampled (steps {span})")
    return dt


def _window_min(x: np.ndarray, lo: int, hi: int) -> np.ndarray:
    """out[k] = min(x[k+lo .. k+hi]) over the samples that exist, +inf where none do (O(n), van Herk; scipy
    imported here, by the first temporal check: a command that checks nothing never pays its import)."""
    from scipy.ndimage import minimum_filter1d

    n = len(x)
    out = np.full(n, np.inf)
    if lo < n:
        width = min(hi, n - 1) - lo + 1
        ahead = minimum_filter1d(x, size=width, mode="constant", cval=np.inf, origin=-(width // 2))
        out[: n - lo] = ahead[lo:]
    return out


def _window_max(x: np.ndarray, lo: int, hi: int) -> np.ndarray:
    """out[k] = max(x[k+lo .. k+hi]) over the samples that exist, -inf where none do."""
    return -_window_min(-x, lo, hi)


def _until_unbounded(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """out[k] = max over j >= k of min(right[j], min left[k..j-1]), by a doubling suffix scan in O(n log n).

    Each sample is the map x -> max(a, min(b, x)) with a = right[k], b = left[k]; out[k] is the composition of
    the maps k..n-1 applied to -inf. Composing two such maps gives another: (a1, b1) o (a2, b2) =
    (max(a1, min(b1, a2)), min(b1, b2)).
    """
    a, b = right.copy(), left.copy()
    shift = 1
    while shift < len(a):
        a[:-shift] = np.maximum(a[:-shift], np.minimum(b[:-shift], a[shift:]))
        b[:-shift] = np.minimum(b[:-shift], b[shift:])
        shift *= 2
    return a


def _shift(x: np.ndarray, lo: int, fill: float) -> np.ndarray:
    """out[k] = x[k+lo], ``fill`` past the end."""
    out = np.full(len(x), fill)
    out[: max(len(x) - lo, 0)] = x[lo:]
    return out


_ARITH = {"+": np.add, "-": np.subtract, "*": np.multiply, "/": np.divide}


class Evaluation:
    """The robustness of every sub-formula of one formula over one trace, and the samples that explain it."""

    def __init__(self, formula: Formula, columns: Mapping[str, np.ndarray], t: np.ndarray, dt_s: float | None) -> None:
        self.formula = formula
        self.t = t
        self._columns = columns
        self._dt_s = dt_s
        self._values: dict[int, np.ndarray] = {}
        self.arithmetic_note: str | None = None
        """Where arithmetic first made a value non-finite (division by zero, overflow), or None."""
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            for node in nodes(formula.root):  # children first: value() never recurses
                self.value(node)
            self.robustness = self.value(formula.root)

    def worst_time(self, k: int = 0) -> float:
        """Time [s] of the sample that decides the robustness at sample ``k``."""
        return float(self.t[self.worst_index(k)])

    def worst_index(self, k: int = 0) -> int:
        """Index of the sample deciding the robustness at sample ``k`` (e.g. argmin over an always window)."""
        node = self.formula.root
        while True:
            match node:
                case Not():
                    node = node.operand
                case Logic():
                    left, right = self.value(node.left)[k], self.value(node.right)[k]
                    left_decides = {"and": left <= right, "or": left >= right, "implies": -left >= right}
                    node = node.left if left_decides[node.op] else node.right
                case Temporal():
                    lo, hi = self.window(node.bounds, k)
                    if lo > hi:
                        return k
                    window = self.value(node.operand)[lo : hi + 1]
                    k = lo + int(np.argmin(window) if node.op == "always" else np.argmax(window))
                    node = node.operand
                case Until():
                    node, k = self._until_witness(node, k)
                case _:
                    return k

    def _until_witness(self, node: Until, k: int) -> tuple[Node, int]:
        """Operand and sample deciding ``node`` at ``k``: the best reach j, then right[j] or left[k..j-1]."""
        lo, hi = self.window(node.bounds, k)
        if lo > hi:
            return node.left, k
        left, right = self.value(node.left), self.value(node.right)
        hold = np.minimum.accumulate(np.concatenate(([np.inf], left[k:hi])))  # hold[j-k] = min left[k..j-1]
        terms = np.minimum(right[lo : hi + 1], hold[lo - k :])
        j = lo + int(np.argmax(terms))
        if right[j] <= hold[j - k]:
            return node.right, j
        return node.left, k + int(np.argmin(left[k:j]))

    def window(self, bounds: Bounds | None, k: int) -> tuple[int, int]:
        """The sample indices [lo, hi] ``bounds`` covers from sample ``k``, truncated at the trace end."""
        n = len(self.t)
        if bounds is None:
            return k, n - 1
        return k + self.samples(bounds.lo_s), min(k + self.samples(bounds.hi_s), n - 1)

    def samples(self, bound_s: float) -> int:
        """A time bound as a number of samples (for a single sample, any positive bound lies past the end)."""
        if self._dt_s is None:
            return 0 if bound_s == 0 else 1
        count = bound_s / self._dt_s
        if abs(count - round(count)) > 1e-6 * max(1.0, count):
            raise SpecError(
                f"formula {quoted(self.formula.text)}: bound {bound_s:g} s is not a multiple of the sample step "
                f"{self._dt_s:g} s"
            )
        return round(count)

    def value(self, node: Node | Term) -> np.ndarray:
        """The robustness (or arithmetic value) of ``node`` at every sample, computed once."""
        key = id(node)
        if key not in self._values:
            self._values[key] = self._compute(node)
        return self._values[key]

    def _compute(self, node: Node | Term) -> np.ndarray:
        n = len(self.t)
        match node:
            case Const():
                return np.broadcast_to(np.float64(node.value), (n,))
            case Signal():
                if node.name not in self._columns:
                    raise SpecError(
                        f"formula {quoted(self.formula.text)}: unknown signal '{node.name}' at position {node.pos}"
                    )
                return np.asarray(self._columns[node.name], dtype=float)
            case Unary(op="-"):
                return -self.value(node.operand)
            case Unary(op="abs"):
                return np.abs(self.value(node.operand))
            case Arith():
                return self._arith(node)
            case Compare(op="<" | "<="):
                return self.value(node.right) - self.value(node.left)
            case Compare(op=">" | ">="):
                return self.value(node.left) - self.value(node.right)
            case Compare(op="=="):
                return -np.abs(self.value(node.left) - self.value(node.right))
            case Compare(op="!=="):
                return np.abs(self.value(node.left) - self.value(node.right))
            case Not():
                return -self.value(node.operand)
            case Logic():
                left, right = self.value(node.left), self.value(node.right)
                if node.op == "and":
                    return np.minimum(left, right)
                return np.maximum(-left if node.op == "implies" else left, right)
            case Temporal():
                return self._temporal(node)
            case Until():
                return self._until(node)
        raise TypeError(f"unknown STL node {node!r}")

    def _arith(self, node: Arith) -> np.ndarray:
        """``left op right``; the first sample where finite operands give a non-finite value is noted."""
        left, right = self.value(node.left), self.value(node.right)
        out = _ARITH[node.op](left, right)
        if self.arithmetic_note is None:
            bad = ~np.isfinite(out) & np.isfinite(left) & np.isfinite(right)
            if bad.any():
                k = int(np.argmax(bad))
                what = "division by zero" if node.op == "/" and right[k] == 0 else f"overflow in '{node.op}'"
                self.arithmetic_note = f"{what} at t = {self.t[k]:.3f} s"
        return out

    def _temporal(self, node: Temporal) -> np.ndarray:
        x = self.value(node.operand)
        sign = 1.0 if node.op == "always" else -1.0  # eventually f = -always(-f)
        if node.bounds is None:
            return sign * np.minimum.accumulate(sign * x[::-1])[::-1]
        return sign * _window_min(sign * x, self.samples(node.bounds.lo_s), self.samples(node.bounds.hi_s))

    def _until(self, node: Until) -> np.ndarray:
        """f until[a:b] g = always[0:a-1] f  and  eventually[a:b] g  and  (f until g) shifted by a samples."""
        left, right = self.value(node.left), self.value(node.right)
        unbounded = _until_unbounded(left, right)
        if node.bounds is None:
            return unbounded
        lo, hi = self.samples(node.bounds.lo_s), self.samples(node.bounds.hi_s)
        hold = _window_min(left, 0, lo - 1) if lo > 0 else np.inf
        return np.minimum(np.minimum(hold, _window_max(right, lo, hi)), _shift(unbounded, lo, -np.inf))
