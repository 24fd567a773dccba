"""Tokenizer for the mission language (grammar in docs/missions.md).

Token kinds: ``NUM`` (value float, ASCII digits only), ``STR`` (value str), ``VAR`` (``$name``,
value ``name``), ``IDENT`` (bare word: keyword, option or function name), ``OP`` (punctuation,
value the text) and a final ``EOF``. ``#`` starts a comment that runs to the end of the line.
Lines and columns are 1-based; a tab counts as one column. Tokens are produced lazily
(:func:`iter_tokens`), so an error or a limit (:mod:`gcs.mission.limits`) stops reading at once.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass

from gcs.errors import MissionParseError
from gcs.mission.limits import MAX_STRING_CHARS, MAX_TOKEN_CHARS, MAX_TOKENS

__all__ = ["Token", "iter_tokens", "tokenize"]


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
    re.VERBOSE | re.ASCII,  # \d is 0-9 only: "１" or "٧" is not a digit here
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
    """Split ``text`` into tokens, ending with one ``EOF`` token (see :func:`iter_tokens`)."""
    return list(iter_tokens(text, path))


def iter_tokens(text: str, path: str = "<string>") -> Iterator[Token]:
    """Yield the tokens of ``text`` one by one, ending with one ``EOF`` token.

    Raises MissionParseError at the first character that starts no token, at a token longer
    than its limit, or at the token past MAX_TOKENS.
    """
    pos, line, line_start, count = 0, 1, 0, 0
    while pos < len(text):
        m = _TOKEN_RE.match(text, pos)
        col = pos - line_start + 1
        if m is None:
            ch = text[pos]
            if ch == '"':
                raise MissionParseError(path, line, col, "unterminated string")
            if ch == "$":
                raise MissionParseError(path, line, col, "expected a variable name after '$'")
            raise MissionParseError(path, line, col, f"unexpected character {ch!r}")
        kind, lexeme = m.lastgroup, m.group()
        pos = m.end()
        if kind == "nl":
            line, line_start = line + 1, pos
            continue
        if kind in ("ws", "comment"):
            continue
        count += 1
        if count > MAX_TOKENS:
            raise MissionParseError(path, line, col, f"more than {MAX_TOKENS} tokens in the script")
        limit = MAX_STRING_CHARS + 2 if kind == "str" else MAX_TOKEN_CHARS
        if len(lexeme) > limit:
            what = f"string longer than {MAX_STRING_CHARS}" if kind == "str" \
                else f"{'number' if kind == 'num' else 'name'} longer than {MAX_TOKEN_CHARS}"
            raise MissionParseError(path, line, col, f"{what} characters")
        end_col = col + len(lexeme)
        if kind == "num":
            yield Token("NUM", float(lexeme), line, col, end_col)
        elif kind == "var":
            yield Token("VAR", lexeme[1:], line, col, end_col)
        elif kind == "ident":
            yield Token("IDENT", lexeme, line, col, end_col)
        elif kind == "str":
            yield Token("STR", _unescape(lexeme[1:-1], path, line, col), line, col, end_col)
        else:
            yield Token("OP", lexeme, line, col, end_col)
    eof_col = pos - line_start + 1
    yield Token("EOF", "", line, eof_col, eof_col)
