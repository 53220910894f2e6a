"""Numbers in text and CSV tables: one grammar of numbers, one CSV reader, one check of what a column may hold.

:func:`read_csv` is the one reader of every CSV table the product reads (closed-loop logs,
identification data, ballbar traces): the file's checks, then a :class:`CsvTable` whose columns are
read as checked numbers (:meth:`CsvTable.numbers`), each refusal naming the line and the column. What a
table's numbers may be is checked in one place for every reader and format: :func:`check_values`
(finite, within the bound of the column's :class:`Quantity`: :data:`POSITION_MM`, :data:`COMMAND_V`,
...) and :func:`check_sample_period` (increasing, 1 µs to 1 s).
"""

from __future__ import annotations

import csv
import difflib
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from twin.errors import TwinError
from twin.io.files import brief, read_input_text, shown

# ------------------------------------------------------------------ numbers and lists in text

# The one grammar of a number written in text (CSV fields, G-code words, flags, configuration files): ASCII
# digits with an optional sign, point and exponent. Python's float() and int() also take "1_000", full-width or
# Arabic-Indic digits, "0x10" (int(x, 0)), inner spaces' neighbours and "infinity"; none of those is a number here.
DECIMAL = r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)"
"""A decimal without exponent (what G-code words take)."""
NUMERAL = DECIMAL + r"(?:[eE][+-]?[0-9]+)?"
"""A decimal with an optional exponent."""
NOT_FINITE = r"[+-]?(?:nan|inf|infinity)"
"""The words for NaN and infinity (case-insensitive): read only to be refused in their own sentence."""
_WHOLE_TEXT = re.compile(r"[+-]?[0-9]+")
_NUMBER_TEXT = re.compile(NUMERAL)
_NOT_FINITE_TEXT = re.compile(NOT_FINITE, re.IGNORECASE)
MAX_DIGITS = 40
"""Longest run of digits a whole number may have (2**63 has 19; a 400-digit integer is a mistake)."""


def parse_number(text: Any, *, where: str, error: type[TwinError] = TwinError, whole: bool = False) -> float | int:
    """A finite number from text written in the one grammar (:data:`NUMERAL`), or one ``error`` naming ``where``.

    v = parse_number(" -1.5e-3 ", where="--feed-mm-s")       # -0.0015
    n = parse_number("12", where="--lookahead", whole=True)  # 12 (an int)

    Leading and trailing blanks are allowed; ``1_000``, ``１２``, ``0x10``,
    ``1e5_0``, ``1 2``, ``true`` are refused; ``nan`` and ``inf`` (or a
    numeral beyond the float range, ``1e999``) are refused as not finite.
    With ``whole`` only digits and a sign are a number (no point, no exponent).
    """
    s = text.strip(" \t\r\n") if isinstance(text, str) else None
    lead = f"{where}: " if where else ""
    if whole:
        if s is None or not _WHOLE_TEXT.fullmatch(s):
            raise error(f"{lead}{brief(text)} is not a whole number; expected ASCII digits such as 12")
        if len(s.lstrip("+-")) > MAX_DIGITS:
            raise error(f"{lead}a whole number of {len(s.lstrip('+-'))} digits; expected at most {MAX_DIGITS}")
        return int(s)
    if s is not None and _NUMBER_TEXT.fullmatch(s):
        v = float(s)
        if math.isfinite(v):
            return v
        raise error(f"{lead}{brief(text)} is beyond the range of a float (about 1.8e308); expected a finite number")
    if s is not None and _NOT_FINITE_TEXT.fullmatch(s):
        raise error(f"{lead}{brief(s)} is not finite; expected a finite number")
    raise error(f"{lead}{brief(text)} is not a number; expected ASCII decimal digits such as 12, -0.5 or 1e-3")


def split_list(text: str, *, where: str, error: type[TwinError] = TwinError, unique: bool = False) -> list[str]:
    """The items of a comma-separated list, stripped; an empty item (``1,,2``, ``1,``, ``,1``), an empty list or,
    with ``unique``, an item given twice refused in one ``error`` naming ``where`` and the item."""
    lead = f"{where}: " if where else ""
    items = [v.strip() for v in str(text).split(",")]
    if not any(items):
        raise error(f"{lead}expected a comma-separated list; got {brief(text)}")
    for k, v in enumerate(items):
        if not v:
            raise error(f"{lead}item {k + 1} of {brief(text)} is empty; expected items separated by single commas")
    if unique:
        check_unique(items, where=where, error=error)
    return items


def check_unique(items: Sequence[Any], *, where: str, error: type[TwinError] = TwinError) -> None:
    """Refuse a list that holds an item twice, naming it (a repeated name is a mistake, not an override)."""
    seen: set = set()
    for v in items:
        if v in seen:
            raise error(f"{where + ': ' if where else ''}{brief(v)} is given twice; expected each once")
        seen.add(v)


# ------------------------------------------------------------------ CSV tables

_NUMERAL = re.compile(r"\s*" + NUMERAL + r"\s*")
_NOT_FINITE = re.compile(r"\s*" + NOT_FINITE + r"\s*", re.IGNORECASE)
MIN_SAMPLE_PERIOD_S = 1e-6
MAX_SAMPLE_PERIOD_S = 1.0
"""The sample periods a table's time column may have, s: from a 1 MHz logger to 1 Hz; outside, the time
column is in another unit (the drives' time constants are tens of ms)."""


@dataclass(frozen=True, eq=False)
class CsvTable:
    """A CSV table as :func:`read_csv` read it: the header (lower case), the rows' fields and their lines.

    Attributes
    ----------
    source : str
        The file.
    what : str
        What the file is, for messages ("log", "data file", "ballbar trace").
    header : tuple of str
    rows : list of list of str
        The fields of every data row, as many as the header's.
    lines : (N,) ndarray of int
        Each row's line in the file (1-based).
    error : type
        The error its refusals raise.
    """

    source: str
    what: str
    header: tuple[str, ...]
    rows: list
    lines: np.ndarray
    error: type[TwinError] = TwinError

    def __post_init__(self) -> None:
        object.__setattr__(self, "_fields_checked", False)

    @property
    def name(self) -> str:
        return f"{self.what} {shown(self.source)}"

    def where(self, k: int, column: str | None = None) -> str:
        """``line N of <what> '<file>'`` (and ``, column 'c'``) for row ``k``."""
        return f"line {self.lines[k]} of {self.name}" + (f", column {column!r}" if column is not None else "")

    def has(self, column: str) -> bool:
        return column in self.header

    def require(self, columns: Sequence[str], expected: str, *, error: type[TwinError]) -> None:
        """Refuse the first of ``columns`` missing, naming the closest column there is (a misspelling)."""
        for c in columns:
            if c not in self.header:
                others = [h for h in self.header if h not in columns]
                close = difflib.get_close_matches(c, others, n=1, cutoff=0.6)
                hint = f" (is {close[0]!r} a misspelling of it?)" if close else ""
                raise error(f"{self.name} has no column {c!r}{hint}; expected {expected}; got {', '.join(self.header)}")

    def text(self, column: str) -> list[str]:
        """A column's fields, stripped (every row first checked to have the header's number of fields)."""
        if not self._fields_checked:
            for k, row in enumerate(self.rows):
                if len(row) != len(self.header):
                    raise self.error(f"{self.where(k)} has {len(row)} fields; expected {len(self.header)} as in the "
                                     f"header")
            object.__setattr__(self, "_fields_checked", True)
        j = self.header.index(column)
        return [row[j].strip() for row in self.rows]

    def numbers(self, column: str, *, error: type[TwinError]) -> np.ndarray:
        """A column as finite numbers; the first field that is not one refused by its line."""
        fields = self.text(column)
        for k, f in enumerate(fields):
            if not _NUMERAL.fullmatch(f):
                if _NOT_FINITE.fullmatch(f):
                    raise error(f"{self.where(k, column)} is {f!r}; expected finite numbers")
                raise error(f"{self.where(k, column)}: {brief(f)} is not a number")
        values = np.array(fields, dtype=float) if fields else np.empty(0)
        check_values(values, Quantity("number", "", math.inf), lambda k: self.where(k, column), error=error)
        return values

    def values(self, column: str, quantity: "Quantity", *, error: type[TwinError] | None = None) -> np.ndarray:
        """A column as finite numbers of ``quantity``'s magnitude (:func:`check_values`), refused by line and column."""
        error = error or self.error
        values = self.numbers(column, error=error)
        check_values(values, quantity, lambda k: self.where(k, column), error=error)
        return values

    def sample_period(self, t_s: np.ndarray, *, error: type[TwinError], column: str = "time_s",
                      rows: np.ndarray | None = None, uniform: bool = True) -> float:
        """The period of a time column, s (:func:`check_sample_period`); ``rows`` its rows of the table (default all)."""
        k_of = np.arange(len(t_s)) if rows is None else np.asarray(rows)
        return check_sample_period(t_s, lambda k: self.where(int(k_of[k])), self.name, error=error, column=column,
                                   uniform=uniform)


# ------------------------------------------------------------------ what a table's numbers may be


@dataclass(frozen=True)
class Quantity:
    """What a column of a table holds: its unit and the largest magnitude a table of that kind can have.

    Attributes
    ----------
    what : str
        The quantity, for messages ("position").
    unit : str
        The column's unit as the file holds it ("mm").
    bound : float
        The largest magnitude accepted, in ``unit``.
    why : str
        Why that bound, for messages ("10 m, beyond any machine's travel").
    """

    what: str
    unit: str
    bound: float
    why: str = ""


TIME_S = Quantity("time stamp", "s", 1e10, "about 300 years of a clock in seconds")
POSITION_MM = Quantity("position", "mm", 1e4, "10 m, beyond the travel of any machine the twin models")
COMMAND_V = Quantity("command", "V", 1e3, "a drive's command; analogue commands are within +-10 V")
MOTOR_ANGLE_RAD = Quantity("motor angle", "rad", 1e6, "10 m of travel on the finest lead (0.1 mm)")
ANGLE_DEG = Quantity("angle", "deg", 1e5, "about 280 turns of a ballbar test")
"""The quantities of the tables the product reads (closed-loop logs, identification data, ballbar traces):
one bound each, so that a typo (``1e300``, a column in another unit) is refused by its line, not computed with."""


def check_values(values: np.ndarray, quantity: Quantity, where, *, error: type[TwinError] = TwinError) -> None:
    """Refuse the first value that is not finite or beyond ``quantity.bound``, naming it by ``where(k)`` (its line).

    check_values(x_mm, POSITION_MM, lambda k: f"line {lines[k]} of log 'a.csv', column 'x_mm'", error=DataError)
    """
    values = np.asarray(values, dtype=float)
    with np.errstate(invalid="ignore"):  # NaN compares False; it is named below
        bad = np.flatnonzero(~np.isfinite(values) | (np.abs(values) > quantity.bound))
    if not bad.size:
        return
    k = int(bad[0])
    v = float(values[k])
    unit = f" {quantity.unit}" if quantity.unit else ""
    if not math.isfinite(v):
        raise error(f"{where(k)} is {v!r}; expected finite numbers")
    why = f" ({quantity.why})" if quantity.why else ""
    raise error(f"{where(k)} is {v:g}{unit}; expected a {quantity.what} of magnitude at most {quantity.bound:g}{unit}"
                f"{why}")


def check_sample_period(t_s: np.ndarray, where, name: str, *, error: type[TwinError] = TwinError,
                        column: str = "time_s", uniform: bool = True) -> float:
    """The period of a time column, s: strictly increasing, steps within 1 % of the median (``uniform``), the median
    within the documented range (:data:`MIN_SAMPLE_PERIOD_S` to :data:`MAX_SAMPLE_PERIOD_S`).

    ``where(k)`` names row ``k`` (``line N of log 'a.csv'``); ``name`` the table. Returns the median step.
    """
    t_s = np.asarray(t_s, dtype=float)
    check_values(t_s, TIME_S, lambda k: f"{where(k)}, column {column!r}", error=error)
    dt = np.diff(t_s)
    if dt.size and np.any(dt <= 0):
        k = int(np.argmax(dt <= 0))
        raise error(f"time must increase: {where(k + 1)} has {column} = {float(t_s[k + 1])!r} after "
                    f"{float(t_s[k])!r}")
    T = float(np.median(dt)) if dt.size else math.nan
    if uniform and dt.size and np.max(np.abs(dt - T)) > 0.01 * T:
        k = int(np.argmax(np.abs(dt - T) > 0.01 * T))
        raise error(f"time steps must be constant (within 1 %): {where(k + 1)} follows a step of "
                    f"{float(dt[k])!r} s against the median {T!r} s")
    if not MIN_SAMPLE_PERIOD_S <= T <= MAX_SAMPLE_PERIOD_S:
        raise error(f"{name} has a sample period of {T!r} s; expected one from {MIN_SAMPLE_PERIOD_S:g} s to "
                    f"{MAX_SAMPLE_PERIOD_S:g} s (a servo or logging rate; {column} is in seconds)")
    return T


def read_csv(path: str | Path, *, what: str, expected: str, error: type[TwinError] = TwinError) -> CsvTable:
    """A CSV table: ``#`` comment lines and blank lines skipped, a header naming the columns, rows of fields.

    table = read_csv("log.csv", what="log", expected="a CSV file", error=DataError)

    Refused in one ``error`` sentence naming the file (and the line): what
    :func:`read_input_text` refuses, no header, a column twice, a field the CSV
    reader cannot read (longer than its limit). Parsing is the standard library's ``csv``; the
    columns' values are read by :meth:`CsvTable.numbers` (a row with more or
    fewer fields than the header is refused when the first column is read, so
    that a missing column is named first).
    """
    text = read_input_text(path, what=what, expected=expected, error=error).removeprefix("\ufeff")
    kept = [(i + 1, ln) for i, ln in enumerate(text.splitlines()) if ln.strip() and not ln.lstrip().startswith("#")]
    name = f"{what} {shown(path)}"
    if not kept:
        raise error(f"{name} is empty; expected a header line and rows of numbers")
    reader = csv.reader(ln for _, ln in kept)
    try:
        parsed = list(reader)
    except csv.Error as exc:  # e.g. a field longer than the csv module's limit (131072 characters)
        raise error(f"line {kept[min(reader.line_num, len(kept)) - 1][0]} of {name} cannot be read as CSV ({exc}); "
                    f"expected {expected}") from None
    header = tuple(c.strip().lower() for c in parsed[0])
    seen: set[str] = set()
    for c in header:
        if c in seen:
            raise error(f"{name} has the column {c!r} twice; expected each column once")
        seen.add(c)
    return CsvTable(source=str(path), what=what, header=header, rows=parsed[1:],
                    lines=np.array([ln for ln, _ in kept[1:]], dtype=int), error=error)
