"""A small, safe evaluator of surface expressions: numbers, + − * / **, parentheses, comparisons
(for ``where``), the functions sin cos tan exp log sqrt abs min max where, the constant pi and the
variables a shape names; nothing else. Python's ``eval`` is never used: the text is tokenized and
parsed here, and evaluated on numpy arrays.

>>> f = parse("2 * x + max(y, 1)", variables=("x", "y"))
>>> float(f(x=1.5, y=0.5))
4.0
"""

from __future__ import annotations

import re
import typing
from collections.abc import Callable

import numpy as np

from ..errors import ShapeError, excerpt

FUNCTIONS: dict[str, tuple[int, Callable]] = {
    "sin": (1, np.sin), "cos": (1, np.cos), "tan": (1, np.tan), "exp": (1, np.exp),
    "log": (1, np.log), "sqrt": (1, np.sqrt), "abs": (1, np.abs),
    "min": (2, np.minimum), "max": (2, np.maximum), "where": (3, np.where),
}
CONSTANTS = {"pi": np.pi}
#: ASCII only: a digit of another script ("٣") or a letter outside A-Z is refused, not read.
_TOKEN = re.compile(r"[ \t\n\r]*(?:([0-9]+\.?[0-9]*(?:[eE][+-]?[0-9]+)?|"
                    r"\.[0-9]+(?:[eE][+-]?[0-9]+)?)|"
                    r"([A-Za-z_][A-Za-z0-9_]*)|(\*\*|<=|>=|==|!=|[-+*/(),<>]))", re.ASCII)
_COMPARE = {"<": np.less, "<=": np.less_equal, ">": np.greater, ">=": np.greater_equal,
            "==": np.equal, "!=": np.not_equal}
MAX_LENGTH = 2000
#: Deepest nesting of parentheses, calls, signs and powers an expression may have.
MAX_NESTING = 50


def _near(text: str, column: int) -> str:
    """A short, escaped excerpt of ``text`` from near ``column`` (1-based): a message quotes an
    expression in at most :data:`~graylitho_cad.errors.EXCERPT_CHARS` characters."""
    start = max(0, column - 9)
    return ("…" if start else "") + excerpt(text[start:])


def parse(text: str, *, variables: tuple[str, ...]) -> Callable[..., np.ndarray]:
    """A function of the named variables (numpy arrays) computing ``text``; a bad expression is
    a :class:`ShapeError` naming the offending token and its column."""
    if not isinstance(text, str) or not text.strip():
        raise ShapeError("the expression is empty")
    if len(text) > MAX_LENGTH:
        raise ShapeError(f"the expression is longer than {MAX_LENGTH} characters")
    tokens = _tokens(text)
    parser = _Parser(tokens, text, set(variables))
    tree = parser.comparison()
    if parser.i < len(tokens):
        kind, value, column = tokens[parser.i]
        raise ShapeError(f"unexpected {excerpt(value)} at column {column} of "
                         f"{_near(text, column)}")

    def evaluate(**values):
        with np.errstate(all="ignore"):
            return np.asarray(_run(tree, values), np.float64)
    return evaluate


def _tokens(text: str) -> list[tuple[str, str, int]]:
    out, i = [], 0
    while i < len(text):
        if text[i:].strip(" \t\n\r") == "":
            break
        match = _TOKEN.match(text, i)
        if not match:
            j = i + len(text[i:]) - len(text[i:].lstrip(" \t\n\r"))
            raise ShapeError(f"unexpected {text[j]!r} at column {j + 1} of {_near(text, j + 1)}"
                             f": only "
                             f"numbers, + - * / **, parentheses, comparisons, "
                             f"{', '.join(FUNCTIONS)}, pi and the variables are allowed")
        number, name, op = match.groups()
        column = match.start(typing.cast(int, match.lastindex)) + 1
        out.append(("number", number, column) if number else ("name", name, column) if name
                   else ("op", op, column))
        i = match.end()
    return out


class _Parser:
    """Recursive descent: comparison > sum > product > unary > power > atom."""

    def __init__(self, tokens, text, variables):
        self.tokens, self.text, self.variables, self.i = tokens, text, variables, 0
        self.depth = 0

    def deeper(self, column: int) -> None:
        """One more level of nesting (a parenthesis, call, sign or power); refused beyond
        :data:`MAX_NESTING`, well before Python's own recursion limit."""
        self.depth += 1
        if self.depth > MAX_NESTING:
            raise ShapeError(f"the expression nests more than {MAX_NESTING} levels deep (at "
                             f"column {column} of {_near(self.text, column)})")

    def peek(self):
        return self.tokens[self.i] if self.i < len(self.tokens) else ("end", "", len(self.text))

    def take(self, value=None):
        token = self.peek()
        if value is not None and token[1] != value:
            shown = "the end" if token[0] == "end" else repr(token[1])
            shown = shown if token[0] == "end" else excerpt(token[1])
            raise ShapeError(f"expected {value!r} but found {shown} at column {token[2]} of "
                             f"{_near(self.text, token[2])}")
        self.i += 1
        return token

    def comparison(self):
        left = self.sum()
        if self.peek()[1] in _COMPARE:
            op = self.take()[1]
            left = ("cmp", op, left, self.sum())
        return left

    def sum(self):
        left = self.product()
        while self.peek()[1] in ("+", "-"):
            op = self.take()[1]
            left = ("bin", op, left, self.product())
        return left

    def product(self):
        left = self.unary()
        while self.peek()[1] in ("*", "/"):
            op = self.take()[1]
            left = ("bin", op, left, self.unary())
        return left

    def unary(self):
        if self.peek()[1] in ("+", "-"):
            op, column = self.take()[1:]
            self.deeper(column)
            inner = self.unary()
            self.depth -= 1
            return ("neg", inner) if op == "-" else inner
        return self.power()

    def power(self):
        base = self.atom()
        if self.peek()[1] == "**":
            self.deeper(self.take()[2])
            exponent = self.unary()  # right-associative, binds tighter than -
            self.depth -= 1
            return ("bin", "**", base, exponent)
        return base

    def atom(self):
        kind, value, column = self.peek()
        if kind == "number":
            self.take()
            return ("num", float(value))
        if kind == "name":
            self.take()
            if value in FUNCTIONS:
                arity = FUNCTIONS[value][0]
                self.take("(")
                self.deeper(column)
                args = [self.comparison()]
                while self.peek()[1] == ",":
                    self.take()
                    args.append(self.comparison())
                self.take(")")
                self.depth -= 1
                if len(args) != arity:
                    raise ShapeError(f"{value} takes {arity} argument"
                                     f"{'s' if arity > 1 else ''}, not {len(args)} (column "
                                     f"{column} of {_near(self.text, column)})")
                return ("call", value, args)
            if value in CONSTANTS:
                return ("num", CONSTANTS[value])
            if value in self.variables:
                return ("var", value)
            known = ", ".join(sorted(self.variables))
            raise ShapeError(f"unknown name {excerpt(value)} at column {column} of "
                             f"{_near(self.text, column)} (variables: {known}; functions: "
                             f"{', '.join(FUNCTIONS)}; pi)")
        if value == "(":
            self.take()
            self.deeper(column)
            inner = self.comparison()
            self.take(")")
            self.depth -= 1
            return inner
        if kind == "end":
            raise ShapeError(f"the expression {_near(self.text, len(self.text))} ends too early")
        raise ShapeError(f"unexpected {excerpt(value)} at column {column} of "
                         f"{_near(self.text, column)}")


def _run(node, values):
    kind = node[0]
    if kind == "num":
        return node[1]
    if kind == "var":
        return values[node[1]]
    if kind == "neg":
        return -_run(node[1], values)
    if kind == "bin":
        a, b = _run(node[2], values), _run(node[3], values)
        op = node[1]
        if op == "+":
            return np.add(a, b)
        if op == "-":
            return np.subtract(a, b)
        if op == "*":
            return np.multiply(a, b)
        if op == "/":
            return np.divide(a, b)
        return np.power(np.asarray(a, np.float64), b)
    if kind == "cmp":
        return _COMPARE[node[1]](_run(node[2], values), _run(node[3], values))
    func = FUNCTIONS[node[1]][1]
    return func(*(_run(a, values) for a in node[2]))
