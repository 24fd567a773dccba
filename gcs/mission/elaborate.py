"""Elaboration: run the script-level interpreter once, at load time, to get the executable plan.

The script only does arithmetic and queues commands; it never waits on vehicles except through
Barrier/Sleep steps, which elaboration records instead of executing. So running it symbolically
(no time) yields, in order, every concrete command each vehicle will get, every loop unrolled and
every expression evaluated. All static checks run here, on concrete values, each raising
MissionParseError at the offending token, before anything flies.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable
from pathlib import Path

from gcs.errors import MissionParseError
from gcs.mission import model as m
from gcs.mission import parser
from gcs.mission import syntax as p
from gcs.mission.limits import (
    MAX_EVALUATIONS,
    MAX_FILE_BYTES,
    MAX_STATEMENTS,
    MAX_WHILE_ITERATIONS,
)

__all__ = ["MAX_STATEMENTS", "MAX_WHILE_ITERATIONS", "elaborate", "load_mission", "parse_mission"]

Value = float | str | tuple[float, ...]
Node = p.Expr | p.Stmt | p.Option

# Command name -> (positional argument names, {option: required}).
_SIGNATURES: dict[str, tuple[tuple[str, ...], dict[str, bool]]] = {
    "takeoff": (("vehicle",), {"alt": True, "speed": False}),
    "goto": (("vehicle", "position"), {"speed": True}),
    "arrive": (("vehicle",), {"timeout": True, "radius": False}),
    "hover": (("vehicle", "seconds"), {}),
    "wait": (("vehicle", "seconds"), {}),
    "land": (("vehicle",), {"speed": False}),
}
_VEHICLE_OPTIONS = {"start": True, "alt": False, "drca": False}
_GROUND_HINTS = {  # commands that need an airborne vehicle -> error text when it is grounded
    "goto": "is on the ground here (take off first)",
    "arrive": "is on the ground here (take off first)",
    "hover": "is on the ground here (take off first, or use 'wait')",
    "land": "is already on the ground here",
}
_FUNCTIONS: dict[str, Callable[..., float]] = {
    "sqrt": math.sqrt, "abs": abs, "min": min, "max": max,
}
_BINARY: dict[str, Callable[[float, float], float | bool]] = {
    "+": operator.add, "-": operator.sub, "*": operator.mul, "/": operator.truediv,
    "<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge,
    "==": operator.eq, "!=": operator.ne,
}


def parse_mission(text: str, path: str = "<string>") -> m.Mission:
    """Parse, elaborate and statically check a mission script. Raises MissionParseError."""
    name = Path(path).stem if not path.startswith("<") else path.strip("<>")
    if len(text) > MAX_FILE_BYTES or len(text.encode("utf-8", "surrogatepass")) > MAX_FILE_BYTES:
        raise _too_large(path)
    return elaborate(parser.parse_program(text, path), name)


def load_mission(path: str | Path) -> m.Mission:
    """Read a ``.mission`` file (UTF-8, at most MAX_FILE_BYTES) and parse it.

    ``Mission.name`` is the file stem. A larger file is refused after reading MAX_FILE_BYTES + 1.
    """
    path = Path(path)
    try:
        with path.open("rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)
        if len(data) > MAX_FILE_BYTES:
            raise _too_large(str(path))
        text = data.decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) else str(exc)
        raise MissionParseError(str(path), 0, 0, f"cannot read mission file: {reason}") from exc
    return parse_mission(text, str(path))


def _too_large(path: str) -> MissionParseError:
    return MissionParseError(path, 0, 0, f"mission file larger than {MAX_FILE_BYTES} bytes")


def elaborate(program: p.Program, name: str) -> m.Mission:
    """Run ``program`` symbolically and return the checked, flat :class:`Mission`."""
    return _Elaborator(program.path).run(program, name)


def _leftmost(expr: p.Expr) -> p.Expr:
    """The node where an expression starts (a Binary node sits at its operator)."""
    while isinstance(expr, p.Binary):
        expr = expr.left
    return expr


def _fmt(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else f"{value:g}"


class _Elaborator:
    def __init__(self, path: str) -> None:
        self.path = path
        self.scopes: list[dict[str, float]] = [{}]
        self.vehicles: dict[int, m.VehicleDecl] = {}
        self.airborne: dict[int, bool] = {}
        self.params: dict[str, float | str] = {}
        self.param_locations: dict[str, tuple[int, int]] = {}
        self.plan: list[m.Step] = []
        self.first_command: p.Command | None = None
        self.budget = MAX_STATEMENTS
        self.evaluations = MAX_EVALUATIONS

    def error(self, node: Node, message: str) -> MissionParseError:
        return MissionParseError(self.path, node.line, node.col, message)

    def run(self, program: p.Program, name: str) -> m.Mission:
        self.block(program.statements, new_scope=False)
        if not self.vehicles:
            raise MissionParseError(self.path, 1, 1, "no vehicles declared "
                                    "(add e.g. 'vehicle 1, start => (0, 0);')")
        return m.Mission(name=name, path=self.path, vehicles=tuple(self.vehicles.values()),
                         params=dict(self.params), param_locations=dict(self.param_locations),
                         plan=tuple(self.plan))

    # -- statements -----------------------------------------------------------------------------
    def block(self, statements: tuple[p.Stmt, ...], *, new_scope: bool = True,
              bind: tuple[str, float] | None = None) -> None:
        if new_scope:
            self.scopes.append({} if bind is None else {bind[0]: bind[1]})
        try:
            for stmt in statements:
                self.statement(stmt)
        finally:
            if new_scope:
                self.scopes.pop()

    def spend(self, node: Node, count: int = 1) -> None:
        self.budget -= count
        if self.budget < 0:
            raise self.error(node, f"the script runs more than {MAX_STATEMENTS} statements "
                                   "and loop iterations")

    def statement(self, stmt: p.Stmt) -> None:
        self.spend(stmt)
        if isinstance(stmt, p.My):
            if stmt.name in self.scopes[-1]:
                raise self.error(stmt, f"${stmt.name} is already declared in this scope")
            self.scopes[-1][stmt.name] = self.number(stmt.value, f"${stmt.name}")
        elif isinstance(stmt, p.Assign):
            scope = next((s for s in reversed(self.scopes) if stmt.name in s), None)
            if scope is None:
                raise self.error(stmt, f"assignment to undeclared variable ${stmt.name} "
                                       f"(declare it with 'my ${stmt.name} = ...;')")
            scope[stmt.name] = self.number(stmt.value, f"${stmt.name}")
        elif isinstance(stmt, p.VehicleStmt):
            self.vehicle(stmt)
        elif isinstance(stmt, p.Param):
            self.param(stmt)
        elif isinstance(stmt, p.Command):
            self.command(stmt)
        elif isinstance(stmt, p.Barrier):
            ids = tuple(self.vehicle_id(e, "barrier") for e in stmt.vehicles) or None
            self.plan.append(m.Barrier(ids, stmt.line, stmt.col))
        elif isinstance(stmt, p.Sleep):
            seconds = self.number(stmt.duration, "sleep: seconds", 0.0, strict=False)
            self.plan.append(m.Sleep(seconds, stmt.line, stmt.col))
        else:
            self.loop(stmt)

    def loop(self, stmt: p.For | p.Repeat | p.While) -> None:
        if isinstance(stmt, p.For):
            first = self.integer(stmt.first, "for: first bound")
            last = self.integer(stmt.last, "for: last bound")
            self.spend(stmt, max(0, last - first + 1))
            for i in range(first, last + 1):
                self.block(stmt.body, bind=(stmt.var, float(i)))
        elif isinstance(stmt, p.Repeat):
            count = self.integer(stmt.count, "repeat: count", minimum=0)
            self.spend(stmt, count)
            for _ in range(count):
                self.block(stmt.body)
        else:
            for _ in range(MAX_WHILE_ITERATIONS):
                if self.number(stmt.cond, "while: condition") == 0.0:
                    return
                self.spend(stmt)
                self.block(stmt.body)
            raise self.error(stmt, f"while: more than {MAX_WHILE_ITERATIONS} iterations "
                                   "(does the condition ever become false?)")

    def param(self, stmt: p.Param) -> None:
        if stmt.name in self.params:
            line, col = self.param_locations[stmt.name]
            raise self.error(stmt, f"param {stmt.name} set twice (first at {line}:{col})")
        value = self.value(stmt.value)
        if isinstance(value, tuple):
            raise self.error(stmt.value, f"param {stmt.name}: value must be a number or a string")
        self.params[stmt.name] = value
        self.param_locations[stmt.name] = (stmt.line, stmt.col)

    def vehicle(self, stmt: p.VehicleStmt) -> None:
        if self.first_command is not None:
            first = self.first_command
            raise self.error(stmt, "vehicle declarations must come before the first command "
                                   f"({first.name} at {first.line}:{first.col})")
        sys_id = self.integer(stmt.sys_id, "vehicle id", minimum=1)
        if sys_id > 255:
            raise self.error(stmt.sys_id, f"vehicle id must be in 1..255, got {sys_id}")
        if sys_id in self.vehicles:
            raise self.error(stmt, f"duplicate vehicle {sys_id} "
                                   f"(first declared at line {self.vehicles[sys_id].line})")
        opts = self.options("vehicle", stmt.options, _VEHICLE_OPTIONS, stmt)
        start = self.position(opts["start"], "vehicle: start", sizes=(2,))
        alt = 0.0
        if "alt" in opts:
            alt = self.number(opts["alt"].value, "vehicle: alt", 0.0, strict=False)
        drca = self.number(opts["drca"].value, "vehicle: drca") if "drca" in opts else 1.0
        if drca not in (0.0, 1.0):
            raise self.error(opts["drca"], f"vehicle: drca must be 0 or 1, got {_fmt(drca)}")
        self.vehicles[sys_id] = m.VehicleDecl(sys_id, (start[0], start[1]), alt, drca == 1.0,
                                              stmt.line, stmt.col)
        self.airborne[sys_id] = alt > 0.0

    def command(self, stmt: p.Command) -> None:
        if self.first_command is None:
            self.first_command = stmt
        positional, allowed = _SIGNATURES[stmt.name]
        if len(stmt.args) != len(positional):
            raise self.error(stmt, f"{stmt.name}: expected {len(positional)} argument(s) "
                                   f"({', '.join(positional)}), got {len(stmt.args)}")
        sys_id = self.vehicle_id(stmt.args[0], stmt.name)
        opts = self.options(stmt.name, stmt.options, allowed, stmt)
        if stmt.name in _GROUND_HINTS and not self.airborne[sys_id]:
            raise self.error(stmt, f"{stmt.name}: vehicle {sys_id} {_GROUND_HINTS[stmt.name]}")
        self.plan.append(m.Issue(sys_id, self.build(stmt, opts)))
        if stmt.name in ("takeoff", "land"):
            self.airborne[sys_id] = stmt.name == "takeoff"

    def build(self, stmt: p.Command, opts: dict[str, p.Option]) -> m.Command:
        name, at = stmt.name, (stmt.line, stmt.col)

        def opt(key: str) -> float | None:
            """An optional option that must be > 0 when given (speed, radius)."""
            return self.number(opts[key].value, f"{name}: {key}", 0.0) if key in opts else None

        def req(key: str) -> float:
            """A required option that must be > 0 (alt, speed, timeout)."""
            return self.number(opts[key].value, f"{name}: {key}", 0.0)

        if name == "takeoff":
            return m.Takeoff(req("alt"), opt("speed"), *at)
        if name == "goto":
            pos = self.position(stmt.args[1], "goto: position", sizes=(2, 3))
            alt = pos[2] if len(pos) == 3 else None
            if alt is not None and alt <= 0.0:
                raise self.error(stmt.args[1], f"goto: alt must be > 0, got {_fmt(alt)}")
            return m.Goto(pos[0], pos[1], alt, req("speed"), *at)
        if name == "arrive":
            return m.Arrive(req("timeout"), opt("radius"), *at)
        if name == "land":
            return m.Land(opt("speed"), *at)
        seconds = self.number(stmt.args[1], f"{name}: seconds", 0.0, strict=False)
        return (m.Hover if name == "hover" else m.Wait)(seconds, *at)

    # -- argument helpers -----------------------------------------------------------------------
    def options(self, what: str, given: tuple[p.Option, ...], allowed: dict[str, bool],
                at: Node) -> dict[str, p.Option]:
        found: dict[str, p.Option] = {}
        for option in given:
            if option.name not in allowed:
                expected = (f"expected: {', '.join(allowed)}" if allowed
                            else f"{what} takes no options")
                raise self.error(option, f"{what}: unknown option '{option.name}' ({expected})")
            if option.name in found:
                raise self.error(option, f"{what}: option '{option.name}' given twice")
            found[option.name] = option
        for key, required in allowed.items():
            if required and key not in found:
                raise self.error(at, f"{what}: missing option '{key} => ...'")
        return found

    def vehicle_id(self, expr: p.Expr, what: str) -> int:
        sys_id = self.integer(expr, f"{what}: vehicle id", minimum=1)
        if sys_id not in self.vehicles:
            declared = ", ".join(str(v) for v in self.vehicles) or "none"
            raise self.error(expr, f"{what}: unknown vehicle {sys_id} (declared: {declared})")
        return sys_id

    def position(self, node: p.Expr | p.Option, what: str, sizes: tuple[int, ...]
                 ) -> tuple[float, ...]:
        expr = node.value if isinstance(node, p.Option) else node
        value = self.value(expr)
        shape = " or ".join(("(north, east)", "(north, east, alt)")[n - 2] for n in sizes)
        if not isinstance(value, tuple) or len(value) not in sizes:
            got = f"{len(value)} values" if isinstance(value, tuple) else repr(value)
            raise self.error(_leftmost(expr), f"{what} must be {shape}, got {got}")
        return value

    def number(self, expr: p.Expr, what: str, minimum: float | None = None,
               strict: bool = True) -> float:
        """Evaluate ``expr`` to a float; with ``minimum``, require > (strict) or >= minimum."""
        value = self.value(expr)
        start = _leftmost(expr)
        if not isinstance(value, float):
            got = "a position" if isinstance(value, tuple) else f"string {value!r}"
            raise self.error(start, f"{what} must be a number, got {got}")
        if minimum is not None and (value <= minimum if strict else value < minimum):
            rel = ">" if strict else ">="
            raise self.error(start, f"{what} must be {rel} {_fmt(minimum)}, got {_fmt(value)}")
        return value

    def integer(self, expr: p.Expr, what: str, minimum: int | None = None) -> int:
        value = self.number(expr, what)
        if not value.is_integer() or (minimum is not None and value < minimum):
            kind = {None: "an integer", 0: "an integer >= 0", 1: "a positive integer"}[minimum]
            raise self.error(expr, f"{what} must be {kind}, got {_fmt(value)}")
        return int(value)

    # -- expressions ----------------------------------------------------------------------------
    def value(self, expr: p.Expr) -> Value:
        self.evaluations -= 1
        if self.evaluations < 0:
            raise self.error(expr, f"the script evaluates more than {MAX_EVALUATIONS} "
                                   "expression terms")
        if isinstance(expr, p.Str):
            return expr.value
        if isinstance(expr, p.Var):
            scope = next((s for s in reversed(self.scopes) if expr.name in s), None)
            if scope is None:
                raise self.error(expr, f"undefined variable ${expr.name}")
            return scope[expr.name]
        if isinstance(expr, p.TupleExpr):
            return tuple(self.number(e, "position coordinate") for e in expr.items)
        if isinstance(expr, p.Num):
            result = expr.value
        elif isinstance(expr, p.Unary):
            operand = self.number(expr.operand, f"operand of unary '{expr.op}'")
            result = -operand if expr.op == "-" else operand
        elif isinstance(expr, p.Call):
            args = [self.number(a, f"argument of {expr.func}()") for a in expr.args]
            if expr.func == "sqrt" and args[0] < 0.0:
                raise self.error(expr, f"sqrt() of a negative number ({_fmt(args[0])})")
            result = float(_FUNCTIONS[expr.func](*args))
        else:
            a = self.number(expr.left, f"left operand of '{expr.op}'")
            b = self.number(expr.right, f"right operand of '{expr.op}'")
            if expr.op == "/" and b == 0.0:
                raise self.error(expr, "division by zero")
            result = float(_BINARY[expr.op](a, b))
        if not math.isfinite(result):
            raise self.error(expr, f"number is not finite ({result})")
        return result
