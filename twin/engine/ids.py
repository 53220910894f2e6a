"""A study's id: a hash of everything that changes its points' results, the content of its input files included.

sweep_id = study_id({"spec": spec.to_dict(), "model": ...}, params=params, files=[("program", "part.ngc")])

A store resumes the rows of the id it holds (:class:`twin.engine.store.SweepStore`),
so the id must change whenever a point's result would: the study's own
description, the machine's parameter values (not the parameter file's name),
the physics step and the servo period, the content of every file a point
reads (a part program, a logged reference, a controller file: hashed, so an
edited file in the same place is another study), and the twin's version.
Sweeps, sensitivity studies and tunings all take their id from
:func:`study_id`.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any, Iterable, Mapping

from twin import io as _io
from twin.errors import TwinError
from twin.io import read_input_bytes
from twin.machine.params import params_to_dict

__all__ = ["file_digest", "study_id"]


def file_digest(path: str | Path, *, what: str = "input file") -> str:
    """SHA-256 of a file's bytes (hex): its content, whatever its name."""
    data = read_input_bytes(path, what=what, expected="a readable file", error=TwinError)
    return hashlib.sha256(data).hexdigest()


def study_id(identity: Mapping[str, Any], *, params=None, files: Iterable[tuple[str, str | Path]] = ()) -> str:
    """16 hex digits of SHA-256 over a study's identity, its machine, its input files' content and the twin's version.

    Parameters
    ----------
    identity : mapping
        What the study itself says (its grid or design, its columns, the
        design model, ...), JSON-ready.
    params : GantryParams, optional
        The machine: its parameter values and, stated apart, its physics time
        step and servo period.
    files : iterable of (role, path)
        The files its points read (``("program", "part.ngc")``); each enters
        by its content's SHA-256.
    """
    doc: dict[str, Any] = {"twin": _io.TWIN_VERSION, "identity": identity}
    if params is not None:
        doc["params"] = params_to_dict(params)
        doc["step"] = {"timestep_s": params.sim.timestep_s, "servo_period_s": params.sim.servo_period_s}
    doc["files"] = sorted([str(role), file_digest(path, what=str(role))] for role, path in files)
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
