"""The twin's exception hierarchy, the lowest floor of the package (it imports nothing of the project).

Every error the twin raises for bad input derives from :class:`TwinError`,
itself a :class:`ValueError`. The controllers raise their own
:class:`~controllers.errors.ControllerError`, because :mod:`controllers`
does not import the twin; :data:`twin.loop.errors.USER_ERRORS` holds both
roots, where the twin first runs a controller.
"""

import functools
import inspect
import math
import numbers
import os
import re
import reprlib
from dataclasses import dataclass
from typing import Any, Callable, Mapping

__all__ = [
    "arg",
    "accepts",
    "Kind",
    "TwinError",
    "ParamsError",
    "PathError",
    "DataError",
    "SimulationError",
    "GcodeError",
]


_ARG = re.compile("\x1f([^\x1e\x1f]*)\x1e([^\x1f]*)\x1f")


def arg(keyword: str, flag: str | None = None) -> str:
    """An argument's name inside an error message: the Python keyword for the library, the flag for the CLI.

    ``raise TwinError(f"{arg('feed_mm_s')} must be positive")`` reads
    "feed_mm_s must be positive" from Python and "--feed-mm-s must be
    positive" from ``twin``; ``arg('force=True', '--force')`` names a flag.
    """
    flag = flag or "--" + keyword.split("=", 1)[0].replace("_", "-")
    return f"\x1f{keyword}\x1e{flag}\x1f"


class TwinError(ValueError):
    """Base of all errors the twin raises for bad input or bad state.

    Its text names arguments as the library's keywords (``feed_mm_s``);
    :meth:`cli_message` gives the same sentence with the command line's
    flags (``--feed-mm-s``), which is what ``twin`` prints.
    """

    def __str__(self) -> str:
        return _ARG.sub(r"\1", super().__str__())

    def cli_message(self) -> str:
        """The message with the command line's flags in place of the keywords."""
        return _ARG.sub(r"\2", super().__str__())


class ParamsError(TwinError):
    """A parameter file or parameter value is missing, malformed or non-physical."""


class PathError(TwinError):
    """A path is ill-defined or would leave the machine's travel."""


class DataError(TwinError):
    """A data file (CSV log, model JSON, experiment TOML) is unusable."""


class SimulationError(TwinError):
    """The simulation diverged or MuJoCo reported a warning during a run."""


class GcodeError(TwinError):
    """A part program cannot be read: the message starts with ``FILE:LINE:``.

    Attributes
    ----------
    file : str
        The program's file name (or "<program>" for text).
    line : int
        1-based line of the offending word.
    """

    def __init__(self, file: str, line: int, message: str) -> None:
        self.file = file
        self.line = line
        super().__init__(f"{file}:{line}: {message}")


# ------------------------------------------------------------------ the public functions' argument check


def _library_only(text: str) -> str:
    """Text the library's message shows and the command line's drops (the function's name)."""
    return f"\x1f{text}\x1e\x1f"


_GOT = reprlib.Repr()
_GOT.maxstring = _GOT.maxother = 60
_GOT.maxlist = _GOT.maxtuple = _GOT.maxdict = 4
_GOT.maxlevel = 2


def a_type(value: Any) -> str:
    """"a GantryParams", "an int": the type of ``value`` with its article."""
    name = type(value).__name__
    return f"{'an' if name[:1].lower() in 'aeiou' else 'a'} {name}"


def got(value: Any) -> str:
    """What a caller passed, for a message: a plain value as its short repr, any other object by its type."""
    if value is None or isinstance(value, (bool, numbers.Number, str, bytes)):
        return _GOT.repr(value)
    if isinstance(value, (list, tuple, dict, set)):
        return f"{a_type(value)} {_GOT.repr(value)}"
    return a_type(value)


@dataclass(frozen=True)
class Kind:
    """What an argument accepts: a test of the value and the words that say what it expects.

    ``Kind("a positive number", lambda v: ...)``; the kinds below cover the common ones.
    ``test`` returns True, or a short reason (str) that follows the value in the message
    (``feeds_mm_s= got a tuple (10, nan); expected ... (item 2 is nan)``).
    """

    expected: str
    test: Callable[[Any], Any]

    def __or__(self, other: "Kind") -> "Kind":
        return Kind(f"{self.expected} or {other.expected}", lambda v: self.test(v) is True or other.test(v))

    def refusal(self, value: Any) -> str | None:
        """None if ``value`` is accepted, else the reason that follows "expected ..." (may be "")."""
        try:
            verdict = self.test(value)
        except Exception:  # a test that cannot even look at the value: refused, not raised bare
            verdict = False
        if verdict is True:
            return None
        return f" ({verdict})" if isinstance(verdict, str) else ""


def is_real(v: Any) -> bool:
    """A real number given as one: an int or float (NumPy's too), not a bool, not text."""
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and type(v).__name__ != "bool_"


def number(*, positive: bool = False, nonnegative: bool = False, nonzero: bool = False, unit: str = "",
           finite: bool = True) -> Kind:
    """A real number (no bool, no text), finite, and positive / non-negative / non-zero where asked."""
    sign = "positive " if positive else "non-negative " if nonnegative else "non-zero " if nonzero else ""
    words = f"a {sign}{'finite ' if finite else ''}number" + (f" of {unit}" if unit else "")
    return Kind(words, lambda v: is_real(v) and (not finite or math.isfinite(v)) and not (positive and v <= 0)
                and not (nonnegative and v < 0) and not (nonzero and v == 0))


def whole(lo: int | None = None, hi: int | None = None, *, what: str = "") -> Kind:
    """An int (NumPy's too; no bool, no float, not 2.0) from ``lo`` to ``hi``."""
    if lo is not None and hi is not None:
        span = f" from {lo} to {'2**63 - 1' if hi == 2**63 - 1 else hi}"
    else:
        span = f" of at least {lo}" if lo is not None else ""
    return Kind(f"a whole number{(' of ' + what) if what else ''}{span}",
                lambda v: isinstance(v, numbers.Integral) and not isinstance(v, bool) and type(v).__name__ != "bool_"
                and (lo is None or v >= lo) and (hi is None or v <= hi))


FLAG = Kind("True or False", lambda v: isinstance(v, bool))
TEXT = Kind("a string", lambda v: isinstance(v, str))
PATH = Kind("a file path (str or pathlib.Path)", lambda v: (isinstance(v, str) and v.strip() != "")
            or (isinstance(v, os.PathLike) and not isinstance(v, bytes)))
CALLABLE = Kind("a function", callable)
NONE = Kind("None", lambda v: v is None)


def choice(*choices: str) -> Kind:
    """One of the given strings."""
    return Kind(f"one of {', '.join(repr(c) for c in choices)}", lambda v: isinstance(v, str) and v in choices)


def instance(*types: type, what: str) -> Kind:
    """An instance of one of ``types``; ``what`` says it for a user ("a twin.Machine (twin.Machine(params=p) makes one)")."""
    return Kind(what, lambda v: isinstance(v, types))


def optional(kind: Kind) -> Kind:
    """None, or what ``kind`` accepts."""
    return Kind(f"None or {kind.expected}", lambda v: v is None or kind.test(v))


def _is_sequence(v: Any) -> bool:
    return not isinstance(v, (str, bytes, Mapping)) and hasattr(v, "__len__") and hasattr(v, "__iter__")


def sequence(item: Kind, *, n: int | None = None, nonempty: bool = True, unique: bool = False,
             what: str | None = None) -> Kind:
    """A list or tuple (any sized iterable but text or a mapping) of items ``item`` accepts.

    The reason of a refusal names the first item at fault (1-based) or the one given twice.
    """
    words = what or f"a sequence{f' of {n}' if n is not None else ''}, each {item.expected}"

    def test(v: Any) -> Any:
        if not _is_sequence(v):
            return False
        items = list(v)
        if n is not None and len(items) != n:
            return f"it holds {len(items)}"
        if nonempty and not items:
            return "it is empty"
        for i, x in enumerate(items):
            if item.test(x) is not True:
                return f"item {i + 1} is {got(x)}"
        if unique:
            for i, x in enumerate(items):
                if x in items[:i]:
                    return f"{got(x)} is given twice"
        return True

    return Kind(words, test)


def accepts(_name: str | None = None, *, _closed: bool = False, **kinds: Kind) -> Callable:
    """A public function that checks its call before it does anything: one :class:`TwinError` per wrong argument.

    @accepts(machine=MACHINE, seed=SEED, feed_mm_s=number(positive=True, unit="mm/s"))
    def run(machine, ..., seed=0, feed_mm_s=30.0): ...

    The call is bound to the signature first (an unknown or missing keyword
    names those it accepts); then each argument given (defaults are not
    checked) against its :class:`Kind`. A kind for a name the signature does
    not have checks that key of its ``**kwargs`` (with ``_closed``, a key of
    ``**kwargs`` without a kind is refused, naming those it takes). The message names the
    function (in the library's text only), the keyword (the flag on the
    command line), what it got and what it accepts:
    ``twin.run: machine= got a GantryParams; expected a twin.Machine (...)``.
    """

    def wrap(func: Callable) -> Callable:
        sig = inspect.signature(func)
        label = _name or f"twin.{func.__qualname__}"
        varkw = next((p.name for p in sig.parameters.values() if p.kind is p.VAR_KEYWORD), None)
        shown = ", ".join(n for n, p in sig.parameters.items() if n not in ("self", "cls")
                          and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD))

        @functools.wraps(func)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            try:
                bound = sig.bind(*args, **kwargs)
            except TypeError as exc:
                raise TwinError(f"{label}: {exc}; it accepts {shown}") from None
            given = dict(bound.arguments)
            if varkw is not None:
                extra = given.pop(varkw, {})
                unknown = [k for k in extra if k not in kinds or k in sig.parameters] if _closed else []
                if unknown:
                    takes = ", ".join([shown, *(k for k in kinds if k not in sig.parameters)])
                    raise TwinError(f"{label}: got an unexpected keyword argument {unknown[0]!r}; it accepts {takes}")
                given.update(extra)
            for key, kind in kinds.items():
                if key in given:
                    reason = kind.refusal(given[key])
                    if reason is not None:
                        raise TwinError(f"{_library_only(label + ': ')}\x1f{key}=\x1e{_flag(key)}\x1f got "
                                        f"{got(given[key])}; expected {kind.expected}{reason}")
            return func(*args, **kwargs)

        wrapper.accepts = dict(kinds)  # what each checked keyword takes (tests and docs read it)
        return wrapper

    return wrap


def _flag(keyword: str) -> str:
    return "--" + keyword.replace("_", "-")


MAX_SEED = 2**63 - 1
SEED = whole(0, MAX_SEED)
"""A seed: the sweep table stores seeds as 64-bit integers."""
