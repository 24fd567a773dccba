"""Limits of the mission language: every script is rejected, with a located one-line error,
long before it can exhaust time, memory or the interpreter's stack (docs/missions.md, "Limits").

A shipped mission uses well under 1 % of each; the limits only stop runaway or hostile input.
"""

from __future__ import annotations

__all__ = [
    "MAX_DEPTH", "MAX_EVALUATIONS", "MAX_FILE_BYTES", "MAX_SOURCE_STATEMENTS", "MAX_STATEMENTS",
    "MAX_STRING_CHARS", "MAX_TOKENS", "MAX_TOKEN_CHARS", "MAX_WHILE_ITERATIONS",
]

MAX_FILE_BYTES = 1 << 20
"""A mission file (or text) larger than this is refused before it is read in full (1 MiB)."""
MAX_TOKENS = 50_000
"""Tokens in one script; tokens are read lazily, so an error stops reading at once."""
MAX_TOKEN_CHARS = 256
"""Characters of one number, name or variable."""
MAX_STRING_CHARS = 1024
"""Characters of one string literal (between the quotes, as written)."""
MAX_DEPTH = 64
"""Nesting levels: blocks, parentheses, function calls, signs and the operators of one
expression chain each add one. Bounds the parser's and the interpreter's recursion."""
MAX_SOURCE_STATEMENTS = 10_000
"""Statements written in the script (loops not unrolled)."""
MAX_STATEMENTS = 100_000
"""Statements plus loop iterations the interpreter may execute (a runaway-script guard)."""
MAX_EVALUATIONS = 200_000
"""Expression nodes the interpreter may evaluate (bounds statements x expression size)."""
MAX_WHILE_ITERATIONS = 10_000
"""A ``while`` loop running more often than this is an error (a loop that never ends)."""
