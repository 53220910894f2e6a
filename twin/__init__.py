"""Digital twin of a ball-screw XY CNC table (Sabau & Dobra 2018).

>>> import twin
>>> machine = twin.Machine.from_toml(None)                     # the paper's machine, or a TOML file
>>> design = twin.design(machine.requested_model(), machine=machine)
>>> result = twin.run(machine, design.controller("pole-placement"), twin.circle(radius_mm=10))
>>> result.metrics.fit_percent.x > 90
True

Importing :mod:`twin` is light: the API's names below are loaded on first
use, and the heavy modules (MuJoCo, Rerun, python-control) only by the
submodules that need them. Every name here lives in a submodule
(docs/api.md lists them with one example each).
"""

from __future__ import annotations

import importlib
from typing import Any

from controllers.states import AXES, INPUTS, OUTPUTS, STATES
from twin.io import TWIN_VERSION as __version__  # noqa: F401 (written once, in twin/io/__init__.py)

# Public name -> the module it lives in (loaded on first access, PEP 562).
_API = {
    "Machine": "twin.machine.machine",
    "LinearModel": "twin.machine.machine",
    "GantryParams": "twin.machine.params",
    "Twin": "twin.machine.sim",
    "PathSpec": "twin.paths.spec",
    "circle": "twin.paths.spec",
    "square": "twin.paths.spec",
    "step": "twin.paths.spec",
    "DEFAULT_FEED_MM_S": "twin.paths.spec",
    "DEFAULT_ACCEL_MM_S2": "twin.paths.spec",
    "Reference": "twin.paths",
    "RunResult": "twin.loop.run",
    "run": "twin.api",
    "Trajectory": "twin.loop.closedloop",
    "Design": "twin.loop.registry",
    "Controller": "twin.loop.registry",
    "CONTROLLERS": "twin.loop.registry",
    "ALL_CONTROLLERS": "twin.loop.registry",
    "ContouringController": "twin.loop.contouring",
    "LoopStability": "twin.loop.registry",
    "RunMetrics": "twin.loop.results",
    "XY": "twin.loop.results",
    "identify": "twin.api",
    "design": "twin.api",
    "ballbar": "twin.api",
    "plan": "twin.api",
    "run_program": "twin.api",
    "resolve_controller": "twin.measured",
    "IdentificationResult": "twin.identification",
    "compare": "twin.measured",
    "calibrate": "twin.measured",
    "read_log": "twin.measured",
    "load_controller_file": "twin.measured",
    "export_controller": "twin.measured.export",
    "friction_sweep": "twin.sweep",
    "sensitivity": "twin.gsa",
    "Study": "twin.gsa",
    "SensitivityResult": "twin.gsa",
    "reproduce": "twin.paper.table1",
    "Reproduction": "twin.paper.table1",
    "TwinError": "twin.errors",
}
# The feature packages, reachable as ``twin.gsa`` and so on after a plain ``import twin`` (loaded on first access).
_SUBPACKAGES = ("machine", "paths", "metrics", "loop", "recording", "engine", "identification", "measured", "iso230",
                "gcode", "tune", "sweep", "gsa", "paper", "api", "errors", "io")

__all__ = ["AXES", "INPUTS", "OUTPUTS", "STATES", *_API]


def __getattr__(name: str) -> Any:
    if name in _API:
        value = getattr(importlib.import_module(_API[name]), name)
    elif name in _SUBPACKAGES:
        value = importlib.import_module(f"twin.{name}")
    else:
        raise AttributeError(f"module 'twin' has no attribute {name!r}")
    globals()[name] = value  # later look-ups skip this hook
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__) | set(_SUBPACKAGES))
