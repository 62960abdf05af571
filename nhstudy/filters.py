"""Row filters from study files, without running code.

A filter is parsed by this module's own grammar and evaluated on a DataFrame's columns; it never
reaches ``eval``, pandas' ``query`` or any name outside the columns it is given::

    filter     := or
    or         := and ("or" and)*
    and        := not ("and" not)*
    not        := "not" not | comparison
    comparison := value [("==" | "!=" | "<" | "<=" | ">" | ">=") value
                         | ["not"] "in" "[" literal ("," literal)* "]"]
    value      := column | literal | "(" or ")"
    literal    := number | 'string' | "string" | true | false

A bare column is true where its value is truthy (a boolean column).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

MAX_LENGTH = 2000  # characters: a filter is a line, not a program
MAX_DEPTH = 40  # nested parentheses and "not"s

_TOKEN = re.compile(
    r"""
    \s*(?:
      (?P<number>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)
    | (?P<string>'[^'\\]*'|"[^"\\]*")
    | (?P<name>[A-Za-z_][A-Za-z0-9_]*)
    | (?P<op>==|!=|<=|>=|<|>|\(|\)|\[|\]|,|-)
    )""",
    re.VERBOSE,
)
_KEYWORDS = {"and", "or", "not", "in", "true", "false"}
_COMPARISONS = {
    "==": np.equal,
    "!=": np.not_equal,
    "<": np.less,
    "<=": np.less_equal,
    ">": np.greater,
    ">=": np.greater_equal,
}


class FilterError(ValueError):
    """A filter that is not in the grammar or names an unknown column; the message says where."""


@dataclass(frozen=True)
class _Token:
    kind: str  # number, string, name, keyword, op, end
    text: str
    position: int


def _tokens(text: str) -> list[_Token]:
    tokens: list[_Token] = []
    position = 0
    while position < len(text):
        if text[position:].strip() == "":
            break
        match = _TOKEN.match(text, position)
        if not match or match.end() == position:
            start = position + len(text[position:]) - len(text[position:].lstrip())
            raise FilterError(f"unexpected character {text[start]!r} at position {start}")
        group = match.lastgroup or ""
        value = match.group(group)
        kind = "keyword" if group == "name" and value in _KEYWORDS else group
        tokens.append(_Token(kind, value, match.start(group)))
        position = match.end()
    tokens.append(_Token("end", "", len(text)))
    return tokens


class _Parser:
    def __init__(self, text: str, frame: pd.DataFrame) -> None:
        self.tokens = _tokens(text)
        self.index = 0
        self.frame = frame
        self.depth = 0

    def peek(self) -> _Token:
        return self.tokens[self.index]

    def take(self, kind: str, text: str | None = None) -> _Token | None:
        token = self.peek()
        if token.kind == kind and (text is None or token.text == text):
            self.index += 1
            return token
        return None

    def expect(self, kind: str, text: str, what: str) -> None:
        if not self.take(kind, text):
            token = self.peek()
            found = repr(token.text) if token.kind != "end" else "the end"
            raise FilterError(f"expected {what} at position {token.position}, found {found}")

    def nested(self) -> None:
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise FilterError(f"nested more than {MAX_DEPTH} deep")

    def parse(self) -> pd.Series:
        result = self.or_()
        token = self.peek()
        if token.kind != "end":
            raise FilterError(f"unexpected {token.text!r} at position {token.position}")
        return _as_mask(result, self.frame)

    def or_(self) -> Any:
        value = self.and_()
        while self.take("keyword", "or"):
            value = _as_mask(value, self.frame) | _as_mask(self.and_(), self.frame)
        return value

    def and_(self) -> Any:
        value = self.not_()
        while self.take("keyword", "and"):
            value = _as_mask(value, self.frame) & _as_mask(self.not_(), self.frame)
        return value

    def not_(self) -> Any:
        if self.take("keyword", "not"):
            self.nested()
            value = ~_as_mask(self.not_(), self.frame)
            self.depth -= 1
            return value
        return self.comparison()

    def comparison(self) -> Any:
        left = self.value()
        token = self.peek()
        if token.kind == "op" and token.text in _COMPARISONS:
            self.index += 1
            right = self.value()
            return pd.Series(_COMPARISONS[token.text](left, right), index=self.frame.index)
        negated = False
        if token.kind == "keyword" and token.text == "not" and self.tokens[self.index + 1].text == "in":
            self.index += 1
            negated = True
        if self.take("keyword", "in"):
            self.expect("op", "[", "'['")
            items = [self.literal()]
            while self.take("op", ","):
                items.append(self.literal())
            self.expect("op", "]", "']'")
            mask = pd.Series(
                np.isin(np.asarray(left, dtype=object), np.asarray(items, dtype=object)), index=self.frame.index
            )
            return ~mask if negated else mask
        return left

    def value(self) -> Any:
        if self.take("op", "("):
            self.nested()
            inner = self.or_()
            self.expect("op", ")", "')'")
            self.depth -= 1
            return inner
        token = self.peek()
        if token.kind == "name":
            self.index += 1
            if token.text not in self.frame.columns:
                raise FilterError(f"unknown column {token.text!r} (expected one of: {', '.join(self.frame.columns)})")
            return self.frame[token.text]
        return self.literal()

    def literal(self) -> Any:
        token = self.peek()
        sign = 1.0
        if token.kind == "op" and token.text == "-":
            self.index += 1
            sign, token = -1.0, self.peek()
            if token.kind != "number":
                raise FilterError(f"expected a number after '-' at position {token.position}")
        if token.kind == "number":
            self.index += 1
            return sign * float(token.text)
        if token.kind == "string":
            self.index += 1
            return token.text[1:-1]
        if token.kind == "keyword" and token.text in ("true", "false"):
            self.index += 1
            return token.text == "true"
        found = repr(token.text) if token.kind != "end" else "the end"
        raise FilterError(f"expected a column, number or string at position {token.position}, found {found}")


def _as_mask(value: Any, frame: pd.DataFrame) -> pd.Series:
    """A boolean Series over the frame's rows (a constant broadcasts)."""
    if isinstance(value, pd.Series):
        return value.fillna(False).astype(bool)
    return pd.Series(bool(value), index=frame.index)


def select(frame: pd.DataFrame, text: str) -> pd.Series:
    """The rows of ``frame`` where the filter ``text`` holds, as a boolean Series.

    Raises FilterError (one line: what was expected, where) for anything outside the grammar.
    """
    if not isinstance(text, str):
        raise FilterError("expected a string")
    if len(text) > MAX_LENGTH:
        raise FilterError(f"{len(text)} characters (expected at most {MAX_LENGTH})")
    if not text.strip():
        raise FilterError("empty (expected a condition)")
    return _Parser(text, frame).parse()
