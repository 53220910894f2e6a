"""The drive train's faults injected on the twin, one at a time and together, recovered by the ballbar
diagnosis: backlash, a lead error on one axis, squareness and a cyclic (pitch) error (``[x] backlash_m``,
``[x] lead_error_ppm``, ``[geometry] squareness_rad``, ``[x] pitch_error_m``).

Each fault within 10 % of its injected size (together within 20 %), and every other term changed by less
than its noise floor against the same machine without the fault. Lead error, squareness and pitch error
on the machine without friction; backlash where friction holds the carriage against the nut in the
direction of travel, as on any real guide, with the friction's own lost motion taken away by the
feed-forward (without friction a carriage in the gap rides on the flank its acceleration presses it
against, docs/ballbar.md section 5), and on the uncompensated machine as the change it makes."""

import dataclasses

import pytest

from twin.iso230 import ballbar_test
from twin.loop import registry
from twin.machine.params import GantryParams

R, FEED = 0.02, 0.04
BACKLASH_M = 20e-6
LEAD_PPM = 500.0
SQUARENESS_RAD = 3e-4
PITCH_M = 2e-6


def _square(p, alpha):
    return dataclasses.replace(p, geometry=dataclasses.replace(p.geometry, squareness_rad=alpha))


@pytest.fixture(scope="module")
def diags():
    p = GantryParams()
    clean = p.without_friction()
    design = registry.Design.of(None, p)

    def run(params, **kw):
        return ballbar_test(params, radius_m=R, feeds_m_s=(FEED,), designs=design, **kw).tests[0].diagnosis

    combined = _square(p.replace_axis("x", backlash_m=BACKLASH_M).replace_axis("y", lead_error_ppm=-400.0), 2e-4)
    return {
        "clean": run(clean),
        "lead_error_x": run(clean.replace_axis("x", lead_error_ppm=LEAD_PPM)),
        "squareness": run(_square(clean, SQUARENESS_RAD)),
        "pitch_error_x": run(clean.replace_axis("x", pitch_error_m=PITCH_M)),
        "compensated": run(p, friction_comp=True),
        "backlash_x": run(p.replace_axis("x", backlash_m=BACKLASH_M), friction_comp=True),
        "friction": run(p),
        "friction_backlash_x": run(p.replace_axis("x", backlash_m=BACKLASH_M)),
        "combined": run(combined, friction_comp=True),
    }


QUANTITIES = ("backlash_x", "backlash_y", "servo_mismatch", "squareness", "scale_mismatch", "center_offset_x",
              "center_offset_y", "cyclic_x", "cyclic_y", "spike_x+", "spike_x-", "spike_y+", "spike_y-")


def _changed(dg, base, keys):
    """The quantities that moved by more than their noise floor against the machine without the fault."""
    q, q0 = dg.quantities(), base.quantities()
    return {k: (q[k], q0[k], dg.noise_floor[k]) for k in keys if abs(q[k] - q0[k]) > dg.noise_floor[k]}


@pytest.mark.parametrize("fault,key,injected", [
    ("lead_error_x", "scale_mismatch", LEAD_PPM * 1e-6),  # X travels 500 ppm too far: X scale over Y's
    ("squareness", "squareness", SQUARENESS_RAD),  # the twin's sign: Y leans towards +X
    ("pitch_error_x", "cyclic_x", PITCH_M),
])
def test_a_geometric_fault_alone_is_recovered_within_10_percent(diags, fault, key, injected):
    dg = diags[fault]
    assert dg.quantities()[key] == pytest.approx(injected, rel=0.10)
    others = [k for k in QUANTITIES if k != key]
    assert _changed(dg, diags["clean"], others) == {}


def test_a_lead_error_is_also_the_axis_scale_the_calibrated_ballbar_reports(diags):
    dg, base = diags["lead_error_x"], diags["clean"]
    # The mean radius grows by R * ppm / 2: with the servo's own radius reduction taken away, X's scale.
    assert dg.scale[0] - base.scale[0] == pytest.approx(LEAD_PPM * 1e-6, rel=0.10)
    assert abs(dg.scale[1] - base.scale[1]) < 0.05 * LEAD_PPM * 1e-6


def test_backlash_alone_is_lost_motion_of_its_size(diags):
    dg = diags["backlash_x"]
    assert dg.backlash_m[0] == pytest.approx(BACKLASH_M, rel=0.10)
    # The feed-forward's own dips at the Y reversals and Y's lost motion are the machine's, untouched.
    others = ("backlash_y", "servo_mismatch", "squareness", "scale_mismatch", "center_offset_x", "center_offset_y",
              "cyclic_x", "cyclic_y", "spike_y+", "spike_y-")
    assert _changed(dg, diags["compensated"], others) == {}


def test_backlash_on_the_uncompensated_machine_adds_its_size_to_the_frictions_lost_motion(diags):
    with_, without = diags["friction_backlash_x"], diags["friction"]
    assert with_.backlash_m[0] - without.backlash_m[0] == pytest.approx(BACKLASH_M, rel=0.10)
    others = ("backlash_y", "squareness", "scale_mismatch", "center_offset_x", "center_offset_y", "servo_mismatch")
    assert _changed(with_, without, others) == {}


def test_three_faults_together_are_recovered_within_20_percent(diags):
    dg = diags["combined"]
    assert dg.backlash_m[0] == pytest.approx(BACKLASH_M, rel=0.20)
    assert dg.squareness_rad == pytest.approx(2e-4, rel=0.20)
    assert dg.scale_mismatch == pytest.approx(0.0 - (-400e-6), rel=0.20)  # Y travels 400 ppm short
