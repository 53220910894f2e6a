"""State-feedback design for the XY table: pole placement, LQR, servo gains.

This package reproduces section IV of Sabau & Dobra (2018): pole placement
with the pre-filter of eq. 19, LQR with the energy-based weights of eq. 36 and
with the paper's modified weights, the discrete-time counterparts at the
servo period, and the mapping of a state-feedback gain onto the gains of a
Trio MC206X style servo loop (section V).

States are ``x = [omega_x, theta_x, omega_y, theta_y]`` (rad/s, rad at the
motor; :data:`controllers.states.STATES`), inputs ``u = [u_x, u_y]`` (V),
outputs ``y = [theta_x, theta_y]`` (rad).

- :mod:`~controllers.design.checks` — :func:`check_shape` and the checks of
  systems, periods, weights and poles every design makes first;
- :mod:`~controllers.design.blocks` — closed-loop poles, the pre-filters of
  eq. 19 (continuous and discrete), the ZOH model;
- :mod:`~controllers.design.place` — pole placement (section IV.A);
- :mod:`~controllers.design.lqr` — energy weights and LQR (section IV.B);
- :mod:`~controllers.design.gains` — typed servo gains and the mapping of K
  onto them (section V);
- :mod:`~controllers.design.paper` — the paper's printed numbers;
- :mod:`~controllers.design.designs` — :func:`design` and its typed result
  (:class:`DesignSet` of :class:`StateFeedbackDesign`), :func:`design_all`
  (its JSON);
- :mod:`~controllers.design.report` — :func:`design_table`, the text report.

Importing this package is light (NumPy only): python-control and SciPy are
imported inside the functions that need them, because
:mod:`controllers.runtime`, which the simulation imports, uses
:func:`check_shape` from here and the simulation must not import
python-control.

References
----------
.. [1] C. Sabau, P. Dobra, "State-feedback control algorithms for a CNC
   machine", 2018. Equation numbers refer to this paper.
"""

from controllers.design.blocks import closed_loop_poles, prefilter, prefilter_d, zoh
from controllers.design.checks import check_shape
from controllers.design.designs import DesignSet, StateFeedbackDesign, design, design_all
from controllers.design.gains import SERVO_GAIN_NAMES, AxisServoGains, ServoGains, servo_gains
from controllers.design.lqr import energy_weights, lqr_design, lqr_design_d
from controllers.design import paper
from controllers.design.paper import *  # noqa: F403 (the names of paper.__all__)
from controllers.design.place import place_design, place_design_d
from controllers.design.report import design_table

__all__ = [
    *paper.__all__,
    "SERVO_GAIN_NAMES",
    "AxisServoGains",
    "ServoGains",
    "StateFeedbackDesign",
    "DesignSet",
    "check_shape",
    "closed_loop_poles",
    "prefilter",
    "prefilter_d",
    "zoh",
    "place_design",
    "place_design_d",
    "energy_weights",
    "lqr_design",
    "lqr_design_d",
    "servo_gains",
    "design",
    "design_all",
    "design_table",
]
