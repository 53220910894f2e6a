"""The machine as the API holds it: its parameters with their source, and a linear model of its drives.

machine = Machine.from_toml("examples/params/heavy_table.toml")   # or None: the paper's
model = machine.requested_model()                                 # eq. 17's form (LinearModel)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from controllers.states import INPUTS, OUTPUTS, STATES
from twin.errors import PATH, Kind, TwinError, a_type, accepts, instance, optional
from twin.machine.linear import paper_model
from twin.machine.model_file import load_model_file
from twin.machine.params import GantryParams, load_params

__all__ = ["LinearModel", "Machine", "MACHINE", "MACHINE_OR_PARAMS", "MODEL"]


@dataclass(frozen=True)
class LinearModel:
    """A continuous linear model of the two drives in the paper's form (eqs. 8–11).

    Attributes
    ----------
    A : (4, 4) ndarray
        States ``twin.STATES`` (ω_x, θ_x, ω_y, θ_y), rad/s and rad at the motor.
    B : (4, 2) ndarray
        Inputs (u_x, u_y), V.
    C : (2, 4) ndarray
        Outputs (θ_x, θ_y), rad.
    D : (2, 2) ndarray
    source : str
        Where it comes from (the paper's eq. 17, the twin linearised, an identified model).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    source: str

    @classmethod
    def paper(cls, source: str = "paper (eq. 17, B[0,1] = 26.65)") -> "LinearModel":
        """The paper's identified model, eq. 17 (with B[0,1] = 26.65 of eq. 16)."""
        return cls(*paper_model(), source=source)

    @classmethod
    @accepts(path=PATH)
    def from_file(cls, path: str | Path) -> "LinearModel":
        """A model file written by ``twin identify --out``."""
        return cls(*load_model_file(path), source=f"identified model {path}")

    def to_control(self):
        """The model as a python-control :class:`control.StateSpace` (continuous; states, inputs and outputs named
        ``twin.STATES``, ``twin.INPUTS``, ``twin.OUTPUTS``)."""
        import control  # python-control, loaded when a model is exported

        return control.ss(self.A, self.B, self.C, self.D, states=list(STATES), inputs=list(INPUTS),
                          outputs=list(OUTPUTS), name="twin")

    @classmethod
    def from_control(cls, system, source: str = "a python-control StateSpace") -> "LinearModel":
        """A model from a continuous python-control state space of the twin's shape (4 states, 2 inputs, 2 outputs).

        Named signals are taken in the twin's order (``twin.STATES``, ...); a
        discrete system, another shape or other names are refused.
        """
        import control  # python-control, loaded when a model is imported

        if not isinstance(system, control.StateSpace):
            raise TwinError(f"from_control takes a control.StateSpace (control.ss(A, B, C, D)); got "
                            f"{type(system).__name__}")
        if system.isdtime(strict=True):
            raise TwinError(f"from_control takes a continuous system; this one is discrete (dt = {system.dt}), "
                            f"convert it first (e.g. d2c) or give the continuous model")
        shape = (system.nstates, system.ninputs, system.noutputs)
        if shape != (len(STATES), len(INPUTS), len(OUTPUTS)):
            raise TwinError(f"from_control takes {len(STATES)} states, {len(INPUTS)} inputs and {len(OUTPUTS)} outputs "
                            f"({', '.join(STATES)}; {', '.join(INPUTS)}; {', '.join(OUTPUTS)}); got {shape[0]}, "
                            f"{shape[1]} and {shape[2]}")
        A, B, C, D = (np.asarray(m, dtype=float) for m in (system.A, system.B, system.C, system.D))
        order = []
        for names, want, what in ((system.state_labels, STATES, "states"), (system.input_labels, INPUTS, "inputs"),
                                  (system.output_labels, OUTPUTS, "outputs")):
            if set(names) == set(want):
                order.append([list(names).index(n) for n in want])
            elif all(n.startswith(("x[", "u[", "y[")) for n in names):  # python-control's default names
                order.append(list(range(len(want))))
            else:
                raise TwinError(f"from_control: the system's {what} are named {', '.join(names)}; expected "
                                f"{', '.join(want)} (or python-control's default names, taken in that order)")
        xs, us, ys = order
        A, B, C, D = A[np.ix_(xs, xs)], B[np.ix_(xs, us)], C[np.ix_(ys, xs)], D[np.ix_(ys, us)]
        if not all(np.isfinite(m).all() for m in (A, B, C, D)):
            raise TwinError("from_control: the system's matrices hold a NaN or an infinity; expected finite numbers")
        return cls(A, B, C, D, source=source)


@dataclass(frozen=True)
class Machine:
    """The simulated machine: its parameters (SI) and where they came from.

    machine = Machine.from_toml("examples/params/heavy_table.toml")   # or None: the paper's

    Attributes
    ----------
    params : GantryParams
        Every parameter of the twin (:mod:`twin.machine.params`).
    source : str
        The parameter file, or "the paper's machine".
    """

    params: GantryParams = field(default_factory=GantryParams)
    source: str = "the paper's machine"

    def __post_init__(self) -> None:
        if not isinstance(self.params, GantryParams):
            raise TwinError(f"twin.Machine: params= got {a_type(self.params)}; expected a twin.GantryParams "
                            f"(twin.Machine.from_toml(path) reads a parameter file)")

    @classmethod
    @accepts(path=optional(PATH))
    def from_toml(cls, path: str | Path | None) -> "Machine":
        """The machine of a TOML parameter file; ``None`` gives the paper's."""
        return cls(load_params(path), "the paper's machine" if path is None else str(path))

    @property
    def servo_period_s(self) -> float:
        return self.params.sim.servo_period_s

    def requested_model(self) -> LinearModel:
        """The model the parameters ask for (K_M, T_M and the coupling in eq. 17's form)."""
        return LinearModel(*self.params.linear_model(), source=f"requested by {self.source}")

    def linear_model(self) -> LinearModel:
        """The twin linearised at rest with friction off (MuJoCo's ``mjd_transitionFD``), as ``twin model``."""
        from twin.machine.linearise import (
            linearise,  # MuJoCo, loaded when a model is linearised
        )

        return LinearModel(*linearise(self.params), source=f"the twin of {self.source}, linearised")


MACHINE = instance(Machine, what="a twin.Machine (twin.Machine(params=p) makes one from a GantryParams, "
                   "twin.Machine.from_toml(path) from a file)")
"""The kind of a ``machine=`` argument (:func:`twin.errors.accepts`)."""
MACHINE_OR_PARAMS = instance(Machine, GantryParams, what="a twin.Machine or a twin.GantryParams")
MODEL = Kind("a model with A, B and C (a twin.LinearModel, twin.identify's result), or None for the machine's own "
             "(pass the machine as machine=)", lambda v: v is None or (not isinstance(v, Machine)
                                                                       and all(hasattr(v, k) for k in "ABC")))
