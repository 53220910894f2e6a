"""A closed-loop log in a MATLAB ``.mat`` file, read as it comes: plain variables, a struct of arrays, a dSPACE capture.

values, lines = read_mat_columns("capture.mat", wanted, columns=None)

Three layouts are read without conversion (``scipy.io.loadmat``, v4 to v7.2):

- **plain variables**: each column of the contract a variable of its own
  name, or named by the column map as ``var`` (a vector) or ``var[j]``
  (signal ``j``, 0-based, of a matrix whose longer dimension is the samples);
- **a struct of arrays** (``output.time``, ``output.CH1in``, ...): the map
  names ``struct.field`` (or ``struct.field[j]``); a field that carries a
  contract name is found without one;
- **a dSPACE ControlDesk capture**: one struct with ``X`` (``X.Data``: the
  time) and ``Y`` (an array of signals, each with ``Name`` and ``Data``).
  Signals are found by their names: a reference is a signal whose path names
  a reference (``Feed Reference DataX``), a measured position one that names
  feedback, an encoder or a position (``Encoder Feedback X``), a command one
  that names a command, a control or a DAC and no reference; the axis is the
  ``X`` or ``Y`` that ends a block of the path. The map may name any signal
  by a part of its name (``x_mm=Encoder Feedback X``).

Every refusal is one :class:`~twin.errors.DataError` naming the file and the
variable, field or signal, and what there is to choose from.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from twin.errors import DataError, arg
from twin.io import check_input_file

__all__ = ["read_mat_columns", "dspace_signals"]

_REF = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)(?:\.([A-Za-z_][A-Za-z0-9_]*))?\s*(?:\[\s*(\d+)\s*\])?\s*$")
_TIME_NAMES = ("time_s", "time", "t")


def _load(path: Path) -> dict[str, Any]:
    from scipy.io import loadmat  # SciPy, loaded when a .mat file is read

    check_input_file(path, what="log", expected="a MATLAB .mat file", error=DataError)
    try:
        mat = loadmat(str(path))
    except (ValueError, TypeError, OSError, NotImplementedError) as exc:
        raise DataError(f"log {str(path)!r} cannot be read as a MATLAB .mat file ({exc}); expected a v4-v7.2 .mat "
                        f"file (v7.3 is HDF5: save with -v7)") from None
    return {k: v for k, v in mat.items() if not k.startswith("__")}


def _struct(a: Any) -> np.void | None:
    """The one element of a 1 x 1 MATLAB struct, or None."""
    if isinstance(a, np.ndarray) and a.dtype.names and a.size == 1:
        return a.reshape(-1)[0]
    return None


def _vector(a: Any, j: int | None, what: str, name: str, spec: str, c: str) -> np.ndarray:
    a = np.asarray(a)
    if not np.issubdtype(a.dtype, np.number) or a.ndim > 2:
        raise DataError(f"{what} of {name} (for {c}) is not a numeric vector or matrix")
    if j is not None:
        # Samples run along the longer dimension: N x k (columns are signals) or k x N (rows are).
        signals = 1 if a.ndim == 2 and a.shape[0] >= a.shape[1] else 0
        if a.ndim != 2 or j >= a.shape[signals]:
            raise DataError(f"{what} of {name} has shape {a.shape}; {spec!r} asks for signal {j} (0-based) of "
                            f"{a.shape[signals] if a.ndim == 2 else 1}")
        return (a[:, j] if signals == 1 else a[j, :]).astype(float)
    if a.ndim == 2 and 1 not in a.shape:
        raise DataError(f"{what} of {name} is a {a.shape[0]} x {a.shape[1]} matrix; name one column as "
                        f"{spec.strip()}[j] for {c}")
    return a.reshape(-1).astype(float)


# ------------------------------------------------------------------ dSPACE


def _is_capture(s: np.void | None) -> bool:
    return s is not None and {"X", "Y"} <= set(s.dtype.names) and _struct(s["X"]) is not None


def dspace_signals(capture: np.void) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The time (``X.Data``) and every signal ``{name: data}`` of a dSPACE ControlDesk capture."""
    x = _struct(capture["X"])
    t = np.asarray(x["Data"], dtype=float).reshape(-1)
    out: dict[str, np.ndarray] = {}
    for sig in np.asarray(capture["Y"]).reshape(-1):
        name = " ".join(str(v) for v in np.asarray(sig["Name"]).reshape(-1)) or f"signal {len(out)}"
        out[name] = np.asarray(sig["Data"], dtype=float).reshape(-1)
    return t, out


def _blocks(name: str) -> list[str]:
    return [b.strip() for b in re.split(r'"\s*/\s*"|/', name.strip().strip('"')) if b.strip()]


def _axis(name: str) -> str | None:
    """The axis a signal's path names: an X or Y that ends one of its blocks (``Encoder Feedback X``, ``DataX``)."""
    found = {m.group(1).lower() for b in _blocks(name) for m in [re.search(r"(?:^|[\s_\-]|[a-z])([XYxy])$", b)] if m}
    return found.pop() if len(found) == 1 else None


def _role(name: str) -> str | None:
    low = name.lower()
    if "reference" in low or re.search(r"\bref", low):
        return "ref"
    if any(w in low for w in ("feedback", "encoder", "position", "actual")):
        return "measured"
    if any(w in low for w in ("command", "control", "dac", "voltage")):
        return "command"
    return None


_ROLE_OF = {"x_ref_mm": ("ref", "x"), "y_ref_mm": ("ref", "y"), "x_mm": ("measured", "x"), "y_mm": ("measured", "y"),
            "u_x_v": ("command", "x"), "u_y_v": ("command", "y")}


def _capture_columns(capture: np.void, wanted: Sequence[str], rename: Mapping[str, str], name: str) -> dict[str, np.ndarray]:
    t, signals = dspace_signals(capture)
    listed = "; ".join(signals) or "none"
    out = {"time_s": t}
    for c in wanted:
        if c == "time_s":
            continue
        if c in rename:
            hits = [n for n in signals if rename[c].lower() in n.lower()]
            if len(hits) != 1:
                raise DataError(f"the column map of {name} gives {c} = {rename[c]!r}, which names "
                                f"{'no' if not hits else len(hits)} of its signals; expected a part of exactly one "
                                f"name: {listed}")
        else:
            role, ax = _ROLE_OF[c]
            hits = [n for n in signals if _role(n) == role and _axis(n) == ax]
            if len(hits) > 1:
                raise DataError(f"{name} has {len(hits)} signals that could be {c} ({'; '.join(hits)}); expected "
                                f"a column map naming one ({arg('columns')} {c}=PART_OF_ITS_NAME)")
            if not hits:
                continue
        out[c] = signals[hits[0]]
    return out


# ------------------------------------------------------------------ variables and structs


def _named(mat: dict[str, Any], spec: str, c: str, name: str) -> np.ndarray:
    m = _REF.match(spec)
    if not m:
        raise DataError(f"the column map of {name} gives {c} = {spec!r}; expected a variable name, NAME[j] or "
                        f"STRUCT.FIELD")
    var, fld, j = m.group(1), m.group(2), None if m.group(3) is None else int(m.group(3))
    if var not in mat:
        raise DataError(f"{name} has no variable {var!r} (for {c}); expected a column map naming one of "
                        f"{', '.join(sorted(mat)) or 'its variables'}")
    if fld is None:
        return _vector(mat[var], j, f"variable {var!r}", name, spec, c)
    s = _struct(mat[var])
    if s is None or fld not in s.dtype.names:
        fields = ", ".join(s.dtype.names) if s is not None else "none (it is not a struct)"
        raise DataError(f"variable {var!r} of {name} has no field {fld!r} (for {c}); its fields: {fields}")
    return _vector(s[fld], j, f"field {var}.{fld}", name, spec, c)


def _struct_fields(mat: dict[str, Any]) -> dict[str, np.void]:
    return {k: s for k, v in mat.items() if (s := _struct(v)) is not None}


def _auto(mat: dict[str, Any], c: str) -> str | None:
    """Where column ``c`` is without a map: a variable of its name, or a field of its name in a struct."""
    names = _TIME_NAMES if c == "time_s" else (c,)
    for n in names:
        if n in mat and _struct(mat[n]) is None:
            return n
    for var, s in _struct_fields(mat).items():
        for n in names:
            if n in s.dtype.names:
                return f"{var}.{n}"
    return None


def read_mat_columns(path: str | Path, wanted: Sequence[str], *, columns: Mapping[str, str] | None = None,
                     optional: Sequence[str] = ()) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The contract's columns of a ``.mat`` log, SI as the file holds them (s, mm, V), and each sample's number.

    values, lines = read_mat_columns(path, ["time_s", "x_ref_mm", "x_mm"], columns=None, optional=["u_x_v"])

    ``wanted`` must all be found (refused otherwise, naming what the file
    holds); ``optional`` are read where found. ``lines`` are 1-based sample
    numbers (a .mat file has no lines). The values are checked by the log's reader, as a CSV log's
    (:data:`twin.measured.logs.LOG_QUANTITIES`).
    """
    path = Path(path)
    name = f"log {str(path)!r}"
    mat = _load(path)
    rename = {k.lower(): v.strip() for k, v in (columns or {}).items()}
    captures = [s for s in _struct_fields(mat).values() if _is_capture(s)]
    if len(captures) == 1:
        values = _capture_columns(captures[0], [*wanted, *optional], rename, name)
        _, signals = dspace_signals(captures[0])
        missing = [c for c in wanted if c not in values]
        if missing:
            raise DataError(f"{name} is a dSPACE capture with no signal for {missing[0]}; expected a signal whose "
                            f"name says it (or {arg('columns')} {missing[0]}=PART_OF_ITS_NAME); its signals: "
                            f"{'; '.join(signals)}")
    else:
        values = {}
        for c in (*wanted, *optional):
            spec = rename.get(c) or _auto(mat, c)
            if spec is None:
                if c in wanted:
                    fields = {k: list(s.dtype.names) for k, s in _struct_fields(mat).items()}
                    held = ", ".join(sorted(k for k in mat if k not in fields))
                    held += "".join(f"; struct {k} with fields {', '.join(f)}" for k, f in fields.items())
                    raise DataError(f"{name} has nothing named {c}; expected a column map ({arg('columns')} "
                                    f"{c}=VARIABLE or STRUCT.FIELD); it holds {held or 'nothing'}")
                continue
            values[c] = _named(mat, spec, c, name)
    n = values["time_s"].size
    for c, v in values.items():
        if v.size != n:
            raise DataError(f"{c} of {name} has {v.size} samples; expected {n} as time_s")
    return values, np.arange(n) + 1
