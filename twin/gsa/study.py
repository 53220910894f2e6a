"""A sensitivity study: what is varied over which ranges, by which method, on which runs, scored by which KPIs.

study = study_from_mapping({"param": {"coulomb_n": [0, 30], "viscous_n_s_m": [0, 60]}, "n": 64})
study = load_study("examples/sensitivity.toml")          # the same from a TOML study file

The study file (TOML) has a ``[study]`` table (the keys of :data:`DEFAULTS`)
and a ``[param]`` table of ranges: ``coulomb_n = [0, 30]`` (uniform),
``nut_stiffness_n_m = { low = 5e7, high = 5e8, distribution = "log-uniform" }``,
or the flag's text ``backlash_m = "0:2e-5"`` (``"LO:HI:log"`` for log-uniform),
with sub-tables ``[param.x]`` / ``[param.y]`` for one axis. Flags override
the file's entries (:func:`study_from_sources`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

from controllers.states import AXES
from twin.errors import arg
from twin.gsa.parameters import AXIS_KEYS, DUMMY, Parameter, StudyError, check_name
from twin.io import parse_number, read_toml
from twin.loop.registry import ALL_CONTROLLERS as CONTROLLERS
from twin.paths import KINDS

METHODS = ("sobol", "morris")

KPIS: dict[str, tuple[str, str, str | None]] = {
    "fit_x_percent": ("fit X", "%", None),
    "fit_y_percent": ("fit Y", "%", None),
    "max_contour_error_um": ("max contour error", "µm", None),
    "rms_contour_error_um": ("RMS contour error", "µm", None),
    "reversal_spike_um": ("reversal spike at speed", "µm", "circle"),
    "circular_deviation_um": ("circular deviation G", "µm", "circle"),
}
"""The KPIs a study can score: name -> (label, unit, the one path kind it needs, or None for any path).

``reversal_spike_um`` is the largest radial spike after the quadrant crossings
passed at speed (the crossing at the start holds the break-away from rest);
``circular_deviation_um`` is ISO 230-4's G about the least-squares circle."""

DEFAULTS: dict[str, Any] = {
    "method": "sobol",
    "n": 64,
    "second_order": False,
    "num_levels": 4,
    "controller": ["pole-placement", "servo-designed"],
    "friction_comp": [False],
    "path": "circle",
    "size_mm": 10.0,
    "feed_mm_s": 30.0,
    "accel_mm_s2": 500.0,
    "kpi": None,
    "seed": 0,
    "ff_smooth_rad_s": 1.0,
    "dummy": True,
    "resamples": 1000,
    "conf_level": 0.95,
    "ci_width": 0.05,
    "screen": 0.05,
}
"""The study's keys and their defaults (``kpi`` None: every KPI the path has)."""

MAX_POINTS = 100_000


@dataclass(frozen=True)
class Study:
    """A sensitivity study of the twin.

    Attributes
    ----------
    parameters : tuple of Parameter
        What is varied (the dummy, when asked, is added by :attr:`inputs`).
    method : {"sobol", "morris"}
        Sobol' indices from Saltelli's sampling of a scrambled Sobol'
        sequence, or Morris' elementary effects (screening).
    n : int
        Base samples (Sobol': a power of 2) or trajectories (Morris).
    second_order : bool
        Sobol' second-order indices too (the design grows from N (D + 2) to N (2D + 2) runs).
    num_levels : int
        Morris grid levels (even).
    controller : tuple of str
        Controller names; every sample runs with each.
    friction_comp : tuple of bool
        Coulomb feed-forward off and/or on; every sample runs with each.
    path : str
        ``circle``, ``square`` or a part program ``gcode:<planner>:<file>``.
    size_mm, feed_mm_s, accel_mm_s2 : float
        The path's size (a circle's radius, a square's side), feed and acceleration.
    kpi : tuple of str
        KPIs analysed (:data:`KPIS`).
    seed : int
        Seed of the sampling and of the encoder noise (the same noise for every point).
    ff_smooth_rad_s : float
        The feed-forward's smoothing speed, rad/s.
    dummy : bool
        Add the parameter ``dummy`` that enters nothing (the honesty check).
    resamples : int
        Bootstrap resamples of the confidence intervals.
    conf_level : float
        Confidence level of the intervals.
    ci_width : float
        Widest 95 % interval (on the indices' 0..1 scale) before the study warns that N is too small.
    screen : float
        Least total index (Sobol'), or share of the largest mu* (Morris), that the lower end of a
        parameter's interval must pass to be called influential (the dummy's interval raises it).
    """

    parameters: tuple[Parameter, ...]
    method: str = "sobol"
    n: int = 64
    second_order: bool = False
    num_levels: int = 4
    controller: tuple[str, ...] = ("pole-placement", "servo-designed")
    friction_comp: tuple[bool, ...] = (False,)
    path: str = "circle"
    size_mm: float = 10.0
    feed_mm_s: float = 30.0
    accel_mm_s2: float = 500.0
    kpi: tuple[str, ...] = tuple(KPIS)
    seed: int = 0
    ff_smooth_rad_s: float = 1.0
    dummy: bool = True
    resamples: int = 1000
    conf_level: float = 0.95
    ci_width: float = 0.05
    screen: float = 0.05

    @property
    def inputs(self) -> tuple[Parameter, ...]:
        """The sampled parameters: :attr:`parameters`, then the dummy (when asked and not named already)."""
        if self.dummy and DUMMY not in self.names_given:
            return (*self.parameters, Parameter(DUMMY, 0.0, 1.0))
        return self.parameters

    @property
    def names_given(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @property
    def names(self) -> tuple[str, ...]:
        """The sampled parameters' names, in the design's column order."""
        return tuple(p.name for p in self.inputs)

    @property
    def cases(self) -> tuple[tuple[str, bool], ...]:
        """(controller, friction_comp) pairs: each is analysed on its own."""
        return tuple((c, f) for c in self.controller for f in self.friction_comp)

    @property
    def block_size(self) -> int:
        """Rows of one base sample (Sobol': A, the D rows A_B^i, [the D rows B_A^i], B) or one trajectory (Morris)."""
        d = len(self.inputs)
        if self.method == "morris":
            return d + 1
        return 2 * d + 2 if self.second_order else d + 2

    @property
    def n_samples(self) -> int:
        """Rows of the design (points per case)."""
        return self.n * self.block_size

    @property
    def n_points(self) -> int:
        """Closed-loop runs of the whole study."""
        return self.n_samples * len(self.cases)

    def to_dict(self) -> dict[str, Any]:
        """The study as JSON: every key of :data:`DEFAULTS` and ``param``, the parameters in order."""
        return {
            "method": self.method, "n": self.n, "second_order": self.second_order, "num_levels": self.num_levels,
            "controller": list(self.controller), "friction_comp": list(self.friction_comp), "path": self.path,
            "size_mm": self.size_mm, "feed_mm_s": self.feed_mm_s, "accel_mm_s2": self.accel_mm_s2,
            "kpi": list(self.kpi), "seed": self.seed, "ff_smooth_rad_s": self.ff_smooth_rad_s, "dummy": self.dummy,
            "resamples": self.resamples, "conf_level": self.conf_level, "ci_width": self.ci_width,
            "screen": self.screen,
            "param": [p.to_dict() for p in self.inputs], "points": self.n_points,
        }


# ------------------------------------------------------------------ parsing


def parse_range(name: str, spec: Any, *, where: str = "the study") -> Parameter:
    """A :class:`Parameter` from ``"LO:HI"`` / ``"LO:HI:log"``, ``[LO, HI]`` or ``{low, high, distribution}``."""
    check_name(name, where=where)
    dist = "uniform"
    if isinstance(spec, str):
        parts = [s.strip() for s in spec.split(":")]
        if len(parts) == 3 and parts[2].lower() in ("log", "log-uniform", "loguniform"):
            parts, dist = parts[:2], "log-uniform"
        elif len(parts) == 3 and parts[2].lower() in ("uniform", "lin"):
            parts = parts[:2]
        if len(parts) != 2:
            raise StudyError(f"parameter {name} in {where}: expected a range LO:HI (or LO:HI:log); got {spec!r}")
        lo, hi = (parse_number(v, where=f"parameter {name} in {where}: the {end} end of {spec!r}", error=StudyError)
                  for v, end in zip(parts, ("low", "high")))
    elif isinstance(spec, Mapping):
        unknown = set(spec) - {"low", "high", "distribution"}
        if unknown or "low" not in spec or "high" not in spec:
            raise StudyError(f"parameter {name} in {where}: expected a table with low, high and optionally "
                             f"distribution; got {dict(spec)!r}")
        lo, hi, dist = spec["low"], spec["high"], spec.get("distribution", "uniform")
    elif isinstance(spec, (list, tuple)) and len(spec) == 2:
        lo, hi = spec
    else:
        raise StudyError(f"parameter {name} in {where}: expected a range LO:HI, [LO, HI] or a table "
                         f"{{low, high, distribution}}; got {spec!r}")
    return Parameter(name, lo, hi, dist)


def _params_from(data: Any, where: str) -> tuple[Parameter, ...]:
    if not isinstance(data, Mapping) or not data:
        raise StudyError(f"{where} names no parameter to vary; expected at least one range, "
                         "e.g. --param coulomb_n=0:30 (or [param] coulomb_n = \"0:30\" in the study file)")
    out: list[Parameter] = []
    for k, v in data.items():
        if k in AXES and isinstance(v, Mapping) and not ({"low", "high"} <= set(v)):
            for kk, vv in v.items():
                out.append(parse_range(f"{k}.{kk}", vv, where=where))
        else:
            out.append(parse_range(k, v, where=where))
    names = [p.name for p in out]
    for i, n in enumerate(names):
        if n in names[:i]:
            raise StudyError(f"parameter {n} is given twice in {where}; expected one range per parameter")
    for n in names:
        ax, sep, key = n.partition(".")
        if sep and key in AXIS_KEYS and key in names:
            raise StudyError(f"{where}: {key} is varied on both axes and {n} on {ax.upper()} alone; expected one of "
                             f"the two")
    return tuple(out)


def _bool(where: str, v: Any) -> bool:
    if isinstance(v, bool):
        return v
    if isinstance(v, str) and v.strip().lower() in ("on", "off", "true", "false"):
        return v.strip().lower() in ("on", "true")
    raise StudyError(f"{where} must be true or false (on/off); got {v!r}")


def _int(where: str, v: Any, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise StudyError(f"{where} must be a whole number from {lo} to {hi}; got {v!r}")
    return v


def _positive(where: str, v: Any, unit: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
        raise StudyError(f"{where} must be a positive finite number of {unit}; got {v!r}")
    return float(v)


def _names(where: str, v: Any) -> tuple[str, ...]:
    vals = list(v) if isinstance(v, (list, tuple)) else [v]
    if not vals or not all(isinstance(s, str) and s for s in vals):
        raise StudyError(f"{where} must name at least one; got {v!r}")
    if len(set(vals)) != len(vals):
        raise StudyError(f"{where} lists a name twice; got {vals!r}")
    return tuple(vals)


def study_from_mapping(data: Mapping[str, Any], *, where: str = "the study") -> Study:
    """Build and check a :class:`Study` from the study file's layout (``[study]`` keys and ``param``).

    study = study_from_mapping({"param": {"coulomb_n": "0:30"}, "method": "morris", "n": 10})

    Raises
    ------
    StudyError
        An unknown key, parameter, controller, path, KPI or method; a bad
        range; a Sobol' N that is not a power of 2; a study over the size limit.
    """

    known = set(DEFAULTS) | {"param"}
    for k in data:
        if k not in known:
            raise StudyError(f"unknown key {k!r} in {where}; expected one of {', '.join(sorted(known))}")
    d = {**DEFAULTS, **{k: v for k, v in data.items() if v is not None}}
    params = _params_from(data.get("param"), where)
    method = d["method"]
    if method not in METHODS:
        raise StudyError(f"unknown method {method!r} in {where}; expected one of {', '.join(METHODS)}")
    n = _int(f"{where}: n", d["n"], 2, MAX_POINTS)
    if method == "sobol" and (n < 4 or n & (n - 1)):
        lower = 1 << max(2, n.bit_length() - 1)
        raise StudyError(f"{where}: n must be a power of 2 of at least 4 for Sobol' sampling (the sequence's balance "
                         f"needs it); got {n}, e.g. {lower} or {lower * 2}")
    levels = _int(f"{where}: num_levels", d["num_levels"], 2, 64)
    if levels % 2:
        raise StudyError(f"{where}: num_levels must be even (Morris' grid); got {levels}")
    controllers = _names(f"{where}: controller", d["controller"])
    for c in controllers:
        if c not in CONTROLLERS:
            raise StudyError(f"unknown controller {c!r} in {where}; expected one of {', '.join(CONTROLLERS)}")
    comp_in = d["friction_comp"] if isinstance(d["friction_comp"], (list, tuple)) else [d["friction_comp"]]
    comp = tuple(_bool(f"{where}: friction_comp", v) for v in comp_in)
    if not comp or len(set(comp)) != len(comp):
        raise StudyError(f"{where}: friction_comp must be off, on or both, each once; got {d['friction_comp']!r}")
    path = d["path"]
    if not isinstance(path, str) or (path not in ("circle", "square") and not path.startswith("gcode:")):
        hint = " (a step has no contour to score)" if path in KINDS else ""
        raise StudyError(f"unknown path {path!r} in {where}{hint}; expected circle, square or gcode:<planner>:<file>")
    kind = path if path in KINDS else "program"
    kpi_in = d["kpi"]
    if kpi_in is None:
        kpis = tuple(k for k, (_, _, need) in KPIS.items() if need in (None, kind))
    else:
        kpis = _names(f"{where}: kpi", kpi_in)
        for k in kpis:
            if k not in KPIS:
                raise StudyError(f"unknown KPI {k!r} in {where}; expected one of {', '.join(KPIS)}")
            need = KPIS[k][2]
            if need not in (None, kind):
                raise StudyError(f"{where}: the KPI {k} is defined on a {need} path only; this study runs a {kind}")
    seed = _int(f"{where}: seed", d["seed"], 0, 2**63 - 1)
    resamples = _int(f"{where}: resamples", d["resamples"], 10, 100_000)
    conf = d["conf_level"]
    if isinstance(conf, bool) or not isinstance(conf, (int, float)) or not 0.5 <= conf < 1.0:
        raise StudyError(f"{where}: conf_level must be a number from 0.5 up to (not including) 1; got {conf!r}")
    ci_width = _positive(f"{where}: ci_width", d["ci_width"], "index units")
    screen = d["screen"]
    if isinstance(screen, bool) or not isinstance(screen, (int, float)) or not 0.0 <= screen < 1.0:
        raise StudyError(f"{where}: screen must be a number from 0 up to (not including) 1; got {screen!r}")
    study = Study(
        parameters=params, method=method, n=n, second_order=_bool(f"{where}: second_order", d["second_order"]),
        num_levels=levels, controller=controllers, friction_comp=comp, path=path,
        size_mm=_positive(f"{where}: size_mm", d["size_mm"], "mm"),
        feed_mm_s=_positive(f"{where}: feed_mm_s", d["feed_mm_s"], "mm/s"),
        accel_mm_s2=_positive(f"{where}: accel_mm_s2", d["accel_mm_s2"], "mm/s^2"),
        kpi=kpis, seed=seed, ff_smooth_rad_s=_positive(f"{where}: ff_smooth_rad_s", d["ff_smooth_rad_s"], "rad/s"),
        dummy=_bool(f"{where}: dummy", d["dummy"]), resamples=resamples, conf_level=float(conf), ci_width=ci_width,
        screen=float(screen),
    )
    if study.second_order and method != "sobol":
        raise StudyError(f"{where}: second_order needs method sobol; Morris gives mu*, sigma only")
    if len(study.inputs) < 2 and method == "sobol":
        raise StudyError(f"{where}: a Sobol' study needs at least two parameters (with the dummy: pass dummy = true)")
    if study.n_points > MAX_POINTS:
        raise StudyError(f"{where} has {study.n_points} runs ({study.n_samples} samples x "
                         f"{len(study.cases)} controllers/compensations); expected at most {MAX_POINTS}")
    return study


def load_study(path: str | Path) -> dict[str, Any]:
    """Read a study file (TOML: ``[study]`` and ``[param]``) into the mapping :func:`study_from_mapping` takes."""

    path = Path(path)
    data = read_toml(path, what="study file", error=StudyError)
    for k, v in data.items():
        if k not in ("study", "param"):
            raise StudyError(f"unknown section [{k}] in study file {str(path)!r}; expected [study] and [param]")
        if not isinstance(v, Mapping):
            raise StudyError(f"study file {str(path)!r}: {k} must be a table [{k}]; got {type(v).__name__}")
    out = dict(data.get("study", {}))
    if "param" in out:
        raise StudyError(f"study file {str(path)!r}: put the ranges in their own [param] table, not in [study]")
    if "param" in data:
        out["param"] = data["param"]
    return out


def study_from_sources(config: str | Path | None = None, overrides: Mapping[str, Any] | None = None, *,
                       params: Sequence[str] = ()) -> Study:
    """The study of a study file with flags on top: the CLI's one call.

    Parameters
    ----------
    config : path-like, optional
        The study file.
    overrides : mapping, optional
        Keys of :data:`DEFAULTS` (None values are ignored).
    params : sequence of str
        ``NAME=LO:HI[:log]`` ranges (``--param``), added to or replacing the file's.
    """
    data = load_study(config) if config else {}
    where = f"study file {str(config)!r}" if config else "the study"
    for k, v in (overrides or {}).items():
        if v is not None:
            data[k] = v
    if params:
        ranges = dict(_flat_params(data.get("param", {})))
        given: set[str] = set()
        for text in params:
            name, sep, spec = str(text).partition("=")
            if not sep:
                raise StudyError(f"{arg('params', '--param')} takes NAME=LO:HI (or NAME=LO:HI:log); got {text!r}")
            if name.strip() in given:
                raise StudyError(f"{arg('params', '--param')} gives {name.strip()} twice; expected one range per "
                                 f"parameter")
            given.add(name.strip())
            ranges[name.strip()] = spec.strip()
        data["param"] = ranges
    return study_from_mapping(data, where=where)


def _flat_params(data: Any) -> list[tuple[str, Any]]:
    if not isinstance(data, Mapping):
        return []
    out = []
    for k, v in data.items():
        if k in AXES and isinstance(v, Mapping) and not ({"low", "high"} <= set(v)):
            out += [(f"{k}.{kk}", vv) for kk, vv in v.items()]
        else:
            out.append((k, v))
    return out
