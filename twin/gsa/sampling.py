"""A study's design: SALib's samples of the unit hypercube, and the parameter values they stand for.

design = make_design(study)       # design.unit (rows x D, in [0, 1]), design.values (SI)

SALib samples the unit hypercube (every bound [0, 1]); each column is then
mapped onto its parameter's range and distribution
(:meth:`twin.gsa.parameters.Parameter.value`). The indices of a variance
decomposition do not depend on how the inputs are scaled, so they are those
of the stated distributions; Morris' elementary effects are per unit of the
hypercube, i.e. the change of a KPI across a parameter's whole range.

- Sobol': :func:`SALib.sample.sobol.sample` — Saltelli's scheme on a
  scrambled Sobol' sequence of dimension 2D; N base samples give N (D + 2)
  rows (N (2D + 2) with second order), in blocks A, A_B^1..A_B^D,
  [B_A^1..B_A^D], B (Saltelli 2002; Saltelli et al. 2010).
- Morris: :func:`SALib.sample.morris.sample` — N trajectories of D + 1
  points on a grid of ``num_levels`` levels (Morris 1991), without the
  optimised selection (its cost grows with the pool, not with the model).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True, eq=False)
class SampleDesign:
    """The rows a study runs (per case), in SALib's order.

    Attributes
    ----------
    unit : (rows, D) ndarray
        The samples in the unit hypercube (what SALib's analysis reads), read-only.
    values : (rows, D) ndarray
        The parameter values (SI), read-only.
    names : tuple of str
        The columns' parameter names.
    problem : dict
        SALib's problem definition (unit bounds).
    """

    unit: np.ndarray
    values: np.ndarray
    names: tuple[str, ...]
    problem: dict[str, Any]


def problem_of(study) -> dict[str, Any]:
    """SALib's problem definition of a study: its inputs' names, every bound [0, 1]."""
    names = list(study.names)
    return {"num_vars": len(names), "names": names, "bounds": [[0.0, 1.0]] * len(names)}


def make_design(study) -> SampleDesign:
    """Sample a study's design (deterministic for its seed).

    design = make_design(study)
    """
    problem = problem_of(study)
    seed = int(study.seed) % (2**32)
    if study.method == "sobol":
        from SALib.sample import sobol

        unit = sobol.sample(problem, study.n, calc_second_order=study.second_order, scramble=True, seed=seed)
    else:
        from SALib.sample import morris

        unit = morris.sample(problem, study.n, num_levels=study.num_levels, seed=seed)
    unit = np.clip(np.asarray(unit, dtype=float), 0.0, 1.0)
    values = np.array([[p.value(u) for p, u in zip(study.inputs, row)] for row in unit], dtype=float)
    unit.flags.writeable = False
    values.flags.writeable = False
    return SampleDesign(unit=unit, values=values, names=tuple(study.names), problem=problem)
