"""Recursive-descent parser: tokens → syntax tree (grammar in EBNF in docs/missions.md).

The tree (:mod:`gcs.mission.syntax`) is what the script *says*; :mod:`gcs.mission.elaborate` runs
it to produce the flat, checked :class:`~gcs.mission.model.Mission` plan. Tokens are pulled from
the lexer as needed; nesting and statement count are bounded (:mod:`gcs.mission.limits`), so no
input can exhaust the stack.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

from gcs.errors import MissionParseError
from gcs.mission.lexer import Token, iter_tokens
from gcs.mission.limits import MAX_DEPTH, MAX_SOURCE_STATEMENTS
from gcs.mission.syntax import (
    COMMANDS,
    COMPARISONS,
    FUNCTIONS,
    Assign,
    Barrier,
    Binary,
    Call,
    Command,
    Expr,
    For,
    My,
    Num,
    Option,
    Param,
    Program,
    Repeat,
    Sleep,
    Stmt,
    Str,
    TupleExpr,
    Unary,
    Var,
    VehicleStmt,
    While,
)

__all__ = ["parse_program"]


def parse_program(text: str, path: str = "<string>") -> Program:
    """Parse a whole mission script. Raises MissionParseError on the first syntax error."""
    return _Parser(iter_tokens(text, path), path).program()


class _Parser:
    def __init__(self, tokens: Iterator[Token], path: str) -> None:
        self.source = tokens
        self.tokens: list[Token] = [next(tokens)]
        self.path = path
        self.i = 0
        self.depth = 0  # block nesting: vehicle/param statements only at depth 0
        self.nesting = 0  # blocks, parentheses, calls, signs, operator chains (MAX_DEPTH)
        self.statements = 0
        self.keywords: dict[str, Callable[[Token], Stmt]] = {
            "vehicle": self.stmt_vehicle, "param": self.stmt_param, "my": self.stmt_my,
            "barrier": self.stmt_barrier, "sleep": self.stmt_sleep, "for": self.stmt_for,
            "repeat": self.stmt_repeat, "while": self.stmt_while,
        }

    # -- token helpers --------------------------------------------------------------------------
    @property
    def tok(self) -> Token:
        return self.tokens[self.i]

    def _pull(self, index: int) -> Token:
        """Token ``index``, lexing up to it (the last token is EOF, returned for any later one)."""
        while index >= len(self.tokens) and self.tokens[-1].kind != "EOF":
            self.tokens.append(next(self.source))
        return self.tokens[min(index, len(self.tokens) - 1)]

    def peek(self, ahead: int = 1) -> Token:
        return self._pull(self.i + ahead)

    def advance(self) -> Token:
        tok = self.tokens[self.i]
        self._pull(self.i + 1)
        self.i = min(self.i + 1, len(self.tokens) - 1)
        return tok

    def deeper(self, tok: Token) -> None:
        self.nesting += 1
        if self.nesting > MAX_DEPTH:
            raise self.error(tok, f"nested too deep: more than {MAX_DEPTH} levels of blocks, "
                                  "parentheses, signs and operators")

    @contextmanager
    def nested(self, tok: Token) -> Iterator[None]:
        """One more nesting level while parsing inside ``tok`` (a block, '(', a sign, ...)."""
        self.deeper(tok)
        try:
            yield
        finally:
            self.nesting -= 1

    def error(self, tok: Token, message: str) -> MissionParseError:
        return MissionParseError(self.path, tok.line, tok.col, message)

    def is_op(self, *ops: str) -> bool:
        return self.tok.kind == "OP" and self.tok.value in ops

    def is_word(self, word: str) -> bool:
        return self.tok.kind == "IDENT" and self.tok.value == word

    def expect_op(self, op: str, context: str = "") -> Token:
        if self.is_op(op):
            return self.advance()
        where = f" {context}" if context else ""
        prev = self.tokens[self.i - 1] if self.i > 0 else None
        if prev is not None and prev.line < self.tok.line:
            # A missing ';' at the end of a line is reported where it is missing.
            raise MissionParseError(self.path, prev.line, prev.end_col,
                                    f"expected '{op}'{where}, found {self.tok.describe()}")
        raise self.error(self.tok, f"expected '{op}'{where}, found {self.tok.describe()}")

    def expect_kind(self, kind: str, what: str) -> Token:
        if self.tok.kind != kind:
            raise self.error(self.tok, f"expected {what}, found {self.tok.describe()}")
        return self.advance()

    # -- statements -----------------------------------------------------------------------------
    def program(self) -> Program:
        statements: list[Stmt] = []
        while self.tok.kind != "EOF":
            statements.append(self.statement())
        return Program(self.path, tuple(statements))

    def block(self) -> tuple[Stmt, ...]:
        opening = self.expect_op("{", "to open a block")
        self.depth += 1
        body: list[Stmt] = []
        with self.nested(opening):
            while not self.is_op("}"):
                if self.tok.kind == "EOF":
                    raise self.error(self.tok, "expected '}' to close the block, found end of file")
                body.append(self.statement())
        self.advance()
        self.depth -= 1
        return tuple(body)

    def statement(self) -> Stmt:
        tok = self.tok
        self.statements += 1
        if self.statements > MAX_SOURCE_STATEMENTS:
            raise self.error(tok, f"more than {MAX_SOURCE_STATEMENTS} statements in the script")
        if tok.kind == "VAR":
            self.advance()
            self.expect_op("=", f"after ${tok.value}")
            return self.finish(Assign(str(tok.value), self.expr(), tok.line, tok.col))
        if tok.kind != "IDENT":
            raise self.error(tok, f"expected a statement, found {tok.describe()}")
        word = str(tok.value)
        handler = self.keywords.get(word)
        if handler is not None:
            self.advance()
            return handler(tok)
        if word in COMMANDS:
            self.advance()
            return self.command(tok)
        raise self.error(tok, f"unknown statement '{word}'")

    def finish(self, stmt: Stmt) -> Stmt:
        self.expect_op(";", "at the end of the statement")
        return stmt

    def top_level_only(self, tok: Token) -> None:
        if self.depth:
            raise self.error(tok, f"'{tok.value}' is only allowed at the top level, not in a block")

    def stmt_vehicle(self, tok: Token) -> Stmt:
        self.top_level_only(tok)
        sys_id = self.expr()
        options: list[Option] = []
        while self.is_op(","):
            self.advance()
            options.append(self.option())
        return self.finish(VehicleStmt(sys_id, tuple(options), tok.line, tok.col))

    def stmt_param(self, tok: Token) -> Stmt:
        self.top_level_only(tok)
        name = self.expect_kind("IDENT", "a parameter name after 'param'")
        self.expect_op("=>", f"after param {name.value}")
        return self.finish(Param(str(name.value), self.expr(), name.line, name.col))

    def stmt_my(self, tok: Token) -> Stmt:
        var = self.expect_kind("VAR", "a variable ('$name') after 'my'")
        self.expect_op("=", f"after my ${var.value}")
        return self.finish(My(str(var.value), self.expr(), tok.line, tok.col))

    def stmt_barrier(self, tok: Token) -> Stmt:
        vehicles: list[Expr] = []
        if not self.is_op(";"):
            vehicles.append(self.expr())
            while self.is_op(","):
                self.advance()
                vehicles.append(self.expr())
        return self.finish(Barrier(tuple(vehicles), tok.line, tok.col))

    def stmt_sleep(self, tok: Token) -> Stmt:
        return self.finish(Sleep(self.expr(), tok.line, tok.col))

    def stmt_for(self, tok: Token) -> Stmt:
        if not self.is_word("my"):
            raise self.error(self.tok, f"expected 'my' after 'for', found {self.tok.describe()}")
        self.advance()
        var = self.expect_kind("VAR", "a loop variable ('$name')")
        self.expect_op("(", "before the range")
        first = self.expr()
        self.expect_op("..", "in the range (first..last)")
        last = self.expr()
        self.expect_op(")", "after the range")
        return For(str(var.value), first, last, self.block(), tok.line, tok.col)

    def stmt_repeat(self, tok: Token) -> Stmt:
        count = self.expr()
        return Repeat(count, self.block(), tok.line, tok.col)

    def stmt_while(self, tok: Token) -> Stmt:
        self.expect_op("(", "after 'while'")
        cond = self.expr()
        self.expect_op(")", "after the while condition")
        return While(cond, self.block(), tok.line, tok.col)

    def command(self, tok: Token) -> Stmt:
        args: list[Expr] = []
        options: list[Option] = []
        first = True
        while first or self.is_op(","):
            if not first:
                self.advance()
            first = False
            if self.tok.kind == "IDENT" and self.peek().kind == "OP" and self.peek().value == "=>":
                options.append(self.option())
            elif options:
                raise self.error(self.tok, f"{tok.value}: positional argument after an option")
            else:
                args.append(self.expr())
        return self.finish(Command(str(tok.value), tuple(args), tuple(options), tok.line, tok.col))

    def option(self) -> Option:
        name = self.expect_kind("IDENT", "an option name ('name => value')")
        self.expect_op("=>", f"after option '{name.value}'")
        return Option(str(name.value), self.expr(), name.line, name.col)

    # -- expressions ----------------------------------------------------------------------------
    def expr(self) -> Expr:
        left = self.additive()
        if self.is_op(*COMPARISONS):
            op = self.advance()
            left = Binary(str(op.value), left, self.additive(), op.line, op.col)
            if self.is_op(*COMPARISONS):
                raise self.error(self.tok, "comparisons cannot be chained; use parentheses")
        return left

    def additive(self) -> Expr:
        return self.chain(("+", "-"), self.term)

    def term(self) -> Expr:
        return self.chain(("*", "/"), self.unary)

    def chain(self, ops: tuple[str, ...], operand: Callable[[], Expr]) -> Expr:
        """A left-associative chain ``a op b op c``: each operator nests the tree one deeper."""
        left = operand()
        start = self.nesting
        try:
            while self.is_op(*ops):
                op = self.advance()
                self.deeper(op)
                left = Binary(str(op.value), left, operand(), op.line, op.col)
        finally:
            self.nesting = start
        return left

    def unary(self) -> Expr:
        if self.is_op("-", "+"):
            op = self.advance()
            with self.nested(op):
                return Unary(str(op.value), self.unary(), op.line, op.col)
        return self.primary()

    def primary(self) -> Expr:
        tok = self.tok
        if tok.kind == "NUM":
            self.advance()
            return Num(float(tok.value), tok.line, tok.col)
        if tok.kind == "STR":
            self.advance()
            return Str(str(tok.value), tok.line, tok.col)
        if tok.kind == "VAR":
            self.advance()
            return Var(str(tok.value), tok.line, tok.col)
        if tok.kind == "IDENT":
            return self.call()
        if self.is_op("("):
            self.advance()
            with self.nested(tok):
                items = [self.expr()]
                while self.is_op(","):
                    self.advance()
                    items.append(self.expr())
            self.expect_op(")", "to close the parenthesis")
            return items[0] if len(items) == 1 else TupleExpr(tuple(items), tok.line, tok.col)
        raise self.error(tok, f"expected an expression, found {tok.describe()}")

    def call(self) -> Expr:
        tok = self.advance()
        name = str(tok.value)
        if name not in FUNCTIONS:
            known = ", ".join(sorted(FUNCTIONS))
            hint = f"unknown function '{name}' (known: {known})"
            if not self.is_op("("):
                hint = (f"unexpected '{name}' (an option is written '{name} => value', "
                        "a variable '$name')")
            raise self.error(tok, hint)
        self.expect_op("(", f"after {name}")
        with self.nested(tok):
            args = [self.expr()]
            while self.is_op(","):
                self.advance()
                args.append(self.expr())
        self.expect_op(")", f"to close {name}(...)")
        if len(args) != FUNCTIONS[name]:
            raise self.error(tok, f"{name}() takes {FUNCTIONS[name]} argument(s), got {len(args)}")
        return Call(name, tuple(args), tok.line, tok.col)
