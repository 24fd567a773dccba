"""Tokenizer for the mission language (grammar in docs/missions.md).

Token kinds: ``NUM`` (value float), ``STR`` (value str), ``VAR`` (``$name``, value ``name``),
``IDENT`` (bare word: keyword, option or function name), ``OP`` (punctuation, value the text) and a
final ``EOF``. ``#`` starts a comment that runs to the end of the line. Lines and columns are
1-based; a tab counts as one column.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from gcs.errors import MissionParseError

__all__ = ["Token", "tokenize"]


@dataclass(frozen=True, slots=True)
class Token:
    """One token: ``kind`` (NUM, STR, VAR, IDENT, OP, EOF), its value and where it starts."""

    kind: str
    value: str | float
    line: int
    col: int
    end_col: int
    """Column just past the token's last character (tokens never span lines)."""

    def describe(self) -> str:
        """The token as an error message shows it, e.g. ``'=>'``, ``number 3``, ``end of file``."""
        if self.kind == "EOF":
            return "end of file"
        if self.kind == "NUM":
            return f"number {_fmt_num(float(self.value))}"
        if self.kind == "STR":
            return f"string {self.value!r}"
        if self.kind == "VAR":
            return f"'${self.value}'"
        return f"'{self.value}'"


def _fmt_num(value: float) -> str:
    return str(int(value)) if value.is_integer() else repr(value)


# Longest operators first so that "<=" wins over "<" and ".." over ".".
_OPERATORS = ("=>", "..", "<=", ">=", "==", "!=", "<", ">", "=", "+", "-", "*", "/",
              "(", ")", "{", "}", ",", ";")
_TOKEN_RE = re.compile(
    r"""
    (?P<ws>[ \t\r]+)
  | (?P<nl>\n)
  | (?P<comment>\#[^\n]*)
  | (?P<num>\d+(?:\.\d+)?(?:[eE][+-]?\d+)?)
  | (?P<var>\$[A-Za-z_][A-Za-z0-9_]*)
  | (?P<ident>[A-Za-z_][A-Za-z0-9_]*)
  | (?P<str>"(?:[^"\\\n]|\\.)*")
  | (?P<op>{ops})
    """.replace("{ops}", "|".join(re.escape(op) for op in _OPERATORS)),
    re.VERBOSE,
)
_ESCAPES = {"n": "\n", "t": "\t", '"': '"', "\\": "\\"}


def _unescape(body: str, path: str, line: int, col: int) -> str:
    out: list[str] = []
    chars = iter(enumerate(body))
    for i, ch in chars:
        if ch != "\\":
            out.append(ch)
            continue
        _, esc = next(chars)
        if esc not in _ESCAPES:
            raise MissionParseError(path, line, col + 1 + i, f"unknown escape '\\{esc}' in string")
        out.append(_ESCAPES[esc])
    return "".join(out)


def tokenize(text: str, path: str = "<string>") -> list[Token]:
    """Split ``text`` into tokens, ending with one ``EOF`` token.

    Raises MissionParseError at the first character that starts no token.
    """
    tokens: list[Token] = []
    pos, line, line_start = 0, 1, 0
    while pos < len(text):
        m = _TOKEN_RE.match(text, pos)
        col = pos - line_start + 1
        end_col = col + (len(m.group()) if m else 0)
        if m is None:
            ch = text[pos]
            if ch == '"':
                raise MissionParseError(path, line, col, "unterminated string")
            if ch == "$":
                raise MissionParseError(path, line, col, "expected a variable name after '$'")
            raise MissionParseError(path, line, col, f"unexpected character {ch!r}")
        kind, lexeme = m.lastgroup, m.group()
        if kind == "nl":
            line, line_start = line + 1, m.end()
        elif kind == "num":
            tokens.append(Token("NUM", float(lexeme), line, col, end_col))
        elif kind == "var":
            tokens.append(Token("VAR", lexeme[1:], line, col, end_col))
        elif kind == "ident":
            tokens.append(Token("IDENT", lexeme, line, col, end_col))
        elif kind == "str":
            text_value = _unescape(lexeme[1:-1], path, line, col)
            tokens.append(Token("STR", text_value, line, col, end_col))
        elif kind == "op":
            tokens.append(Token("OP", lexeme, line, col, end_col))
        pos = m.end()
    eof_col = pos - line_start + 1
    tokens.append(Token("EOF", "", line, eof_col, eof_col))
    return tokens
