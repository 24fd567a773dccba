"""Syntax tree of the mission language: what the script *says*, before elaboration.

Built by :mod:`gcs.mission.parser`, run by :mod:`gcs.mission.elaborate`. Every node carries the
1-based ``line``/``col`` of its first token (for a binary operator: of the operator) so that later
checks can point at it.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "COMMANDS", "COMPARISONS", "FUNCTIONS", "Assign", "Barrier", "Binary", "Call", "Command",
    "Expr", "For", "My", "Num", "Option", "Param", "Program", "Repeat", "Sleep", "Stmt", "Str",
    "TupleExpr", "Unary", "Var", "VehicleStmt", "While",
]

COMMANDS = ("takeoff", "goto", "arrive", "hover", "wait", "land")
"""Vehicle commands: each appends to one vehicle's queue."""
FUNCTIONS = {"sqrt": 1, "abs": 1, "min": 2, "max": 2}
"""Built-in functions and their arity."""
COMPARISONS = ("<", "<=", ">", ">=", "==", "!=")


@dataclass(frozen=True, slots=True)
class Num:
    value: float
    line: int
    col: int


@dataclass(frozen=True, slots=True)
class Str:
    value: str
    line: int
    col: int


@dataclass(frozen=True, slots=True)
class Var:
    name: str
    line: int
    col: int


@dataclass(frozen=True, slots=True)
class Unary:
    op: str
    operand: Expr
    line: int
    col: int


@dataclass(frozen=True, slots=True)
class Binary:
    op: str
    left: Expr
    right: Expr
    line: int
    col: int


@dataclass(frozen=True, slots=True)
class Call:
    func: str
    args: tuple[Expr, ...]
    line: int
    col: int


@dataclass(frozen=True, slots=True)
class TupleExpr:
    """A parenthesised list of two or more expressions: a position ``(north, east[, alt])``."""

    items: tuple[Expr, ...]
    line: int
    col: int


Expr = Num | Str | Var | Unary | Binary | Call | TupleExpr


@dataclass(frozen=True, slots=True)
class Option:
    """A keyword argument ``name => value``."""

    name: str
    value: Expr
    line: int
    col: int


@dataclass(frozen=True, slots=True)
class VehicleStmt:
    sys_id: Expr
    options: tuple[Option, ...]
    line: int
    col: int


@dataclass(frozen=True, slots=True)
class Param:
    name: str
    value: Expr
    line: int
    col: int


@dataclass(frozen=True, slots=True)
class My:
    name: str
    value: Expr
    line: int
    col: int


@dataclass(frozen=True, slots=True)
class Assign:
    name: str
    value: Expr
    line: int
    col: int


@dataclass(frozen=True, slots=True)
class Command:
    """A vehicle command: ``name`` in COMMANDS; ``args`` positional (the first is the vehicle)."""

    name: str
    args: tuple[Expr, ...]
    options: tuple[Option, ...]
    line: int
    col: int


@dataclass(frozen=True, slots=True)
class Barrier:
    vehicles: tuple[Expr, ...]
    """Empty: every vehicle."""
    line: int
    col: int


@dataclass(frozen=True, slots=True)
class Sleep:
    duration: Expr
    line: int
    col: int


@dataclass(frozen=True, slots=True)
class For:
    var: str
    first: Expr
    last: Expr
    body: tuple[Stmt, ...]
    line: int
    col: int


@dataclass(frozen=True, slots=True)
class Repeat:
    count: Expr
    body: tuple[Stmt, ...]
    line: int
    col: int


@dataclass(frozen=True, slots=True)
class While:
    cond: Expr
    body: tuple[Stmt, ...]
    line: int
    col: int


Stmt = VehicleStmt | Param | My | Assign | Command | Barrier | Sleep | For | Repeat | While


@dataclass(frozen=True, slots=True)
class Program:
    path: str
    statements: tuple[Stmt, ...]
