"""The lexer of :mod:`twin.gcode.parser`: one line as LinuxCNC reads it, and its bracketed expressions.

ln = LineCursor("G1 X[0.01*3] (a comment)", "part.ngc", 12); ln.s == "G1X[0.01*3]"

Comments ``( )`` and ``;`` are removed, spaces squeezed out and letters
upper-cased; :meth:`LineCursor.value` reads a number, a ``[ ]`` expression
with ``+ - * / MOD **`` (LinuxCNC's precedence) or a unary function of one
(degrees, as LinuxCNC). Every failure is a :class:`~twin.errors.GcodeError`
naming the file and line; so is an expression nested deeper than
:data:`MAX_NESTING` (brackets, functions and signs), before Python's own
recursion limit could end the read with a traceback.
"""

from __future__ import annotations

import math
import re

from twin.errors import GcodeError
from twin.io import DECIMAL

_FUNCTIONS = {
    "ABS": abs, "ACOS": lambda v: math.degrees(math.acos(v)), "ASIN": lambda v: math.degrees(math.asin(v)),
    "COS": lambda v: math.cos(math.radians(v)), "EXP": math.exp, "FIX": math.floor, "FUP": math.ceil,
    "LN": math.log, "ROUND": lambda v: float(math.floor(v + 0.5)), "SIN": lambda v: math.sin(math.radians(v)),
    "SQRT": math.sqrt, "TAN": lambda v: math.tan(math.radians(v)),
}
MAX_NESTING = 64
"""Deepest nesting of one expression: ``[``, a function's argument and a unary sign each add a level."""

_NUMBER = re.compile(DECIMAL)  # the one grammar of twin.io (ASCII digits only: regex \d also takes "１２")


class LineCursor:
    """Cursor over one line with comments removed and spaces squeezed out (upper case)."""

    def __init__(self, text: str, file: str, lineno: int) -> None:
        self.file, self.lineno = file, lineno
        out, i = [], 0
        while i < len(text):
            ch = text[i]
            if ch == "(":
                j = text.find(")", i + 1)
                if j < 0:
                    self.fail("comment '(' is not closed on its line")
                if "(" in text[i + 1 : j]:
                    self.fail("nested comment: '(' inside a comment")
                i = j + 1
                continue
            if ch == ";":
                break
            if ch == ")":
                self.fail("')' without an opening '('")
            if not ch.isspace():
                out.append(ch.upper())
            i += 1
        self.s = "".join(out)
        self.i = 0
        self.depth = 0

    def fail(self, message: str):
        raise GcodeError(self.file, self.lineno, message)

    def peek(self) -> str:
        return self.s[self.i] if self.i < len(self.s) else ""

    def done(self) -> bool:
        return self.i >= len(self.s)

    # -- values -----------------------------------------------------------------------

    def number(self, word: str) -> float:
        m = _NUMBER.match(self.s, self.i)
        if not m:
            self.fail(f"{word} needs a number or a [bracketed expression]; got {self.s[self.i:self.i + 8]!r}")
        self.i = m.end()
        return float(m.group(0))

    def _nest(self, word: str) -> None:
        self.depth += 1
        if self.depth > MAX_NESTING:
            self.fail(f"{word}: the expression nests more than {MAX_NESTING} levels deep (brackets, functions and "
                      f"signs); expected at most {MAX_NESTING}")

    def value(self, word: str) -> float:
        """A real value: a number, an expression, or a unary function of an expression."""
        self._nest(word)
        try:
            return self._value(word)
        finally:
            self.depth -= 1

    def _value(self, word: str) -> float:
        ch = self.peek()
        if ch == "[":
            return self.expression(word)
        if ch == "#":
            self.fail(f"{word}: parameters (#) are not in the supported subset")
        if ch.isalpha():
            for name in ("ATAN", *_FUNCTIONS):
                if self.s.startswith(name, self.i):
                    self.i += len(name)
                    if self.peek() != "[":
                        self.fail(f"{word}: {name} needs a [bracketed] argument")
                    arg = self.expression(word)
                    if name == "ATAN":
                        if not self.s.startswith("/[", self.i):
                            self.fail(f"{word}: ATAN is written ATAN[y]/[x]")
                        self.i += 1
                        return math.degrees(math.atan2(arg, self.expression(word)))
                    try:
                        return float(_FUNCTIONS[name](arg))
                    except (ValueError, OverflowError):
                        self.fail(f"{word}: {name}[{arg:g}] is out of its domain")
            self.fail(f"{word}: unknown function or word at {self.s[self.i:self.i + 8]!r}")
        return self.number(word)

    def expression(self, word: str) -> float:
        """``[ ... ]`` with LinuxCNC's precedence: ** over * / MOD over + -."""
        self.i += 1  # the '['
        v = self._sum(word)
        if self.peek() != "]":
            self.fail(f"{word}: expression not closed with ']'")
        self.i += 1
        return v

    def _sum(self, word: str) -> float:
        v = self._product(word)
        while self.peek() in ("+", "-"):
            op = self.s[self.i]
            self.i += 1
            w = self._product(word)
            v = v + w if op == "+" else v - w
        return v

    def _product(self, word: str) -> float:
        v = self._power(word)
        while True:
            if self.peek() in ("*", "/") and not self.s.startswith("**", self.i):
                op = self.s[self.i]
                self.i += 1
                w = self._power(word)
                if op == "/" and w == 0.0:
                    self.fail(f"{word}: division by zero in an expression")
                v = v * w if op == "*" else v / w
            elif self.s.startswith("MOD", self.i):
                self.i += 3
                w = self._power(word)
                if w == 0.0:
                    self.fail(f"{word}: MOD by zero in an expression")
                v = v - w * math.floor(v / w)
            else:
                return v

    def _power(self, word: str) -> float:
        v = self._operand(word)
        while self.s.startswith("**", self.i):
            self.i += 2
            w = self._operand(word)
            try:
                v = float(v**w)
            except (OverflowError, ZeroDivisionError):
                self.fail(f"{word}: {v:g} ** {w:g} is out of range")
            if isinstance(v, complex) or not math.isfinite(v):
                self.fail(f"{word}: {v} is not a real number")
        return v

    def _operand(self, word: str) -> float:
        sign, depth = 1.0, self.depth
        try:
            while self.peek() in ("-", "+"):  # unary signs inside an expression, each a level of nesting
                self._nest(word)
                sign = -sign if self.s[self.i] == "-" else sign
                self.i += 1
            return sign * self.value(word)
        finally:
            self.depth = depth
