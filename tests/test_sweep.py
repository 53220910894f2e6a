"""Friction model (per direction, Stribeck, at the motor), the friction sweep, its file, executors and CLI."""

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from twin import sweep as sw
from twin.errors import DataError, TwinError
from twin.loop.registry import friction_ff_v
from twin.machine.params import GantryParams
from twin.machine.sim import Twin

ROOT = Path(__file__).resolve().parent.parent
SMALL = {"friction": {"coulomb_n": [0, 10]}, "controller": ["pole-placement"], "size_mm": [2]}


def _strip(rows):
    return [{k: v for k, v in r.items() if k not in sw.NON_DETERMINISTIC} for r in rows]


@pytest.fixture(scope="module")
def designs():
    return sw.prepare_designs(GantryParams(), ("pole-placement", "servo-designed"))


def _ctx(spec, designs, params=None):
    return sw.prepare_context(spec, params or GantryParams(), designs)


# ------------------------------------------------------------------ the friction model


def test_friction_at_the_motor_is_force_times_lead_over_two_pi():
    p = GantryParams().replace_axis("x", coulomb_n=10.0, coulomb_neg_n=12.0, static_n=15.0, viscous_n_s_m=20.0)
    r = p.x.lead_m / (2 * math.pi)
    m = sw.friction_at_motor(p)["x"]
    assert m["coulomb_n_m"] == pytest.approx(10.0 * r)
    assert m["coulomb_neg_n_m"] == pytest.approx(12.0 * r)
    assert m["static_n_m"] == pytest.approx(15.0 * r)
    assert m["viscous_n_m_s_rad"] == pytest.approx(20.0 * r * r)
    assert p.derived().x.coulomb_n_m == pytest.approx(10.0 * r)
    assert m["coulomb_n_m"] * 1e3 == pytest.approx(7.9577, rel=1e-4)  # 5 mm lead: 1 N = 0.796 mN m


@pytest.mark.parametrize("u_v", [3.0, -3.0])
def test_direction_dependent_coulomb_gives_the_analytic_steady_speed(u_v):
    p = GantryParams().without_noise().replace_axis("x", coulomb_n=10.0, coulomb_neg_n=30.0, viscous_n_s_m=200.0)
    d, r = p.derived().x, p.x.m_per_rad
    tw = Twin(p, seed=0)
    for _ in range(1000):
        tw.tick((u_v, 0.0))
    # k_t u - tau_c sign(w) = (b + c) w at steady speed, tau_c by the direction of travel
    # (the guides' force times r, and the nut's drag torque, which has no direction dependence)
    tau = d.coulomb_n_m if u_v > 0 else -p.x.coulomb_negative_n * r
    tau += np.sign(u_v) * d.nut_coulomb_n_m
    w = (d.torque_per_volt_n_m_v * u_v - tau) / (d.damping_n_m_s_rad + d.viscous_n_m_s_rad)
    assert tw.carriage_speed_m_s()[0] == pytest.approx(w * r, rel=1e-6)


def _stribeck_machine():
    return GantryParams().without_noise().replace_axis(
        "x", coulomb_n=10.0, static_n=14.0, stribeck_velocity_m_s=0.002, viscous_n_s_m=0.0)


def test_stribeck_breakaway_lies_at_the_static_friction_not_the_coulomb_level():
    p = _stribeck_machine()
    d, r = p.derived().x, p.x.m_per_rad
    # The nut's drag torque comes on top of the guides' friction.
    u_c, u_s = ((f * r + d.nut_coulomb_n_m) / d.torque_per_volt_n_m_v for f in (10.0, 14.0))
    held, moved = Twin(p, seed=0), Twin(p, seed=0)
    for k in range(1000):
        held.tick((0.5 * (u_c + u_s), 0.0))
        moved.tick((1.1 * u_s, 0.0))
        if k == 99:
            settled = held.carriage_position_m()[0]
    # The command step rings the screw's axial mode, whose overshoot slips the carriage once by
    # well under a micrometre; after that it sticks: it does not break away.
    assert abs(settled) < 1e-6
    assert abs(held.carriage_position_m()[0] - settled) < 1e-9
    assert moved.carriage_position_m()[0] > 1e-4


@pytest.mark.parametrize("v_over_vs", [1.5, 2.5])
def test_stribeck_steady_speed_follows_the_stribeck_curve(v_over_vs):
    p = _stribeck_machine()
    d, r = p.derived().x, p.x.m_per_rad
    v = v_over_vs * 0.002
    friction_n = 10.0 + 4.0 * math.exp(-(v_over_vs**2))  # F(v) = Fc + (Fs - Fc) exp(-(v/vs)^2)
    u = (d.damping_n_m_s_rad * v / r + friction_n * r + d.nut_coulomb_n_m) / d.torque_per_volt_n_m_v
    tw = Twin(p, seed=0)
    for _ in range(2000):
        tw.tick((u, 0.0))
    assert tw.carriage_speed_m_s()[0] == pytest.approx(v, rel=1e-3)


@pytest.mark.slow
# ------------------------------------------------------------------ the grid


def test_grid_expands_in_order_with_stable_unique_point_ids():
    spec = sw.spec_from_mapping({"friction": {"coulomb_n": [0, 5, 10], "x": {"static_n": [12, 20]}},
                                 "controller": ["pole-placement", "lqr-energy"], "friction_comp": ["off", "on"]})
    pts = spec.points()
    assert spec.n_points == len(pts) == 3 * 2 * 2 * 2
    assert spec.dims == ("coulomb_n", "x.static_n")
    assert [p.index for p in pts] == list(range(len(pts)))
    assert pts[0].friction == (("coulomb_n", 0.0), ("x.static_n", 12.0))
    assert pts[1].friction == (("coulomb_n", 0.0), ("x.static_n", 20.0))  # last dimension fastest
    assert (pts[0].controller, pts[0].friction_comp, pts[6].friction_comp) == ("pole-placement", False, True)
    ids = [p.point_id for p in pts]
    assert len(set(ids)) == len(ids) and all(len(i) == 16 for i in ids)
    assert [p.point_id for p in spec.points()] == ids
    # The id is the point's content, not its position: the same point in a larger grid has the same id.
    bigger = sw.spec_from_mapping({"friction": {"coulomb_n": [0, 5, 10, 20], "x": {"static_n": [12, 20]}},
                                   "controller": ["pole-placement", "lqr-energy"], "friction_comp": ["off", "on"]})
    assert set(ids) < {p.point_id for p in bigger.points()}
    assert spec.to_dict()["friction"] == {"coulomb_n": [0.0, 5.0, 10.0], "x": {"static_n": [12.0, 20.0]}}
    assert sw.spec_from_mapping(spec.to_dict()) == spec


def test_a_points_friction_replaces_the_machines_per_the_documented_rules():
    base = GantryParams().replace_axis("x", coulomb_neg_n=14.0, static_n=18.0)
    p = sw.apply_friction(base, [("coulomb_n", 5.0), ("y.viscous_n_s_m", 0.0)])
    assert (p.x.coulomb_n, p.y.coulomb_n) == (5.0, 5.0)  # both axes
    assert p.x.coulomb_neg_n is None and p.x.coulomb_negative_n == 5.0  # a swept Coulomb sets both directions
    assert p.x.static_n == 18.0  # not swept: the parameter file's value
    assert (p.x.viscous_n_s_m, p.y.viscous_n_s_m) == (base.x.viscous_n_s_m, 0.0)  # one axis only
    q = sw.apply_friction(base, [("coulomb_n", 5.0), ("x.coulomb_neg_n", 7.0)])
    assert (q.x.coulomb_negative_n, q.y.coulomb_negative_n) == (7.0, 5.0)
    assert sw.apply_friction(base, []) is base


def test_feed_forward_amplitude_is_the_mean_coulomb_torque_over_the_torque_per_volt():
    p = GantryParams().replace_axis("x", coulomb_n=10.0, coulomb_neg_n=20.0)
    d = p.derived()
    fx, fy = friction_ff_v(p)
    # The nut's drag torque and the guides' mean Coulomb torque, over the torque per volt.
    assert fx == pytest.approx((15.0 * p.x.m_per_rad + p.x.nut_drag_torque_n_m) / d.x.torque_per_volt_n_m_v)
    assert fy == pytest.approx((d.y.coulomb_n_m + p.y.nut_drag_torque_n_m) / d.y.torque_per_volt_n_m_v)


@pytest.mark.parametrize("data, message", [
    ({"controllers": ["lqr-energy"]}, r"unknown key 'controllers' in the sweep; expected one of"),
    ({"controller": ["lqr"]}, r"unknown controller 'lqr' in the sweep; expected one of pole-placement"),
    ({"path": ["spiral"]}, r"unknown path 'spiral' in the sweep; expected one of step, circle, square"),
    ({"friction": {"coulomb_n": []}}, r"friction.coulomb_n must list at least one value; got an empty list"),
    ({"friction": {"coulomb_n": ["a"]}}, r"friction.coulomb_n must be finite numbers of N; got 'a'"),
    ({"friction": {"coulomb_n": [-1]}}, r"friction.coulomb_n must be non-negative numbers of N; got -1.0"),
    ({"friction": {"stribeck_velocity_m_s": [0]}}, r"stribeck_velocity_m_s must be positive numbers of m/s; got 0.0"),
    ({"friction": {"coulomb_n": [5, 5]}}, r"friction.coulomb_n lists 5.0 twice; expected distinct values"),
    ({"friction": {"coulom_n": [5]}}, r"unknown friction key 'coulom_n' in the sweep; expected one of coulomb_n"),
    ({"friction": {"x": {"damping": [1]}}}, r"unknown friction key 'damping' in the sweep friction.x"),
    ({"friction": {"coulomb_n": [1], "x": {"coulomb_n": [2]}}},
     r"friction key 'coulomb_n' is set for both axes and for X alone; expected one of the two"),
    ({"friction_comp": ["maybe"]}, r"friction_comp must be off/on \(or false/true\); got 'maybe'"),
    ({"feed_mm_s": [10, 20]}, r"feed_mm_s takes one number of mm/s; got a list \[10, 20\]"),
    ({"size_mm": [0]}, r"size_mm must be positive numbers of mm; got 0.0"),
    ({"seed": -1}, r"seed must be a non-negative integer; got -1"),
])
def test_bad_grids_are_refused_with_a_clear_message(data, message):
    with pytest.raises(DataError, match=message):
        sw.spec_from_mapping(data)


def test_the_example_experiment_file_is_the_issues_grid():
    spec = sw.spec_from_mapping(sw.load_experiment(ROOT / "examples" / "sweep.toml"))
    assert spec.dims == ("coulomb_n", "viscous_n_s_m")
    assert [len(v) for _, v in spec.friction] == [6, 4]
    assert spec.controller == ("pole-placement", "servo-designed")
    assert spec.n_points == 96


def test_bad_experiment_files_are_refused(tmp_path):
    with pytest.raises(DataError, match=r"experiment file '.*nope.toml' not found; expected a TOML file"):
        sw.load_experiment(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[grid]\ncoulomb_n = [1]\n")
    with pytest.raises(DataError, match=r"unknown section \[grid\] in experiment file .*; expected \[sweep\] and \[friction\]"):
        sw.load_experiment(bad)
    bad.write_text("[sweep\n")
    with pytest.raises(DataError, match=r"is not valid TOML"):
        sw.load_experiment(bad)


def test_a_machine_that_cannot_run_a_path_is_refused_before_any_work(designs):
    spec = sw.spec_from_mapping({**SMALL, "size_mm": [500]})
    with pytest.raises(TwinError, match=r"travel"):
        _ctx(spec, designs)


# ------------------------------------------------------------------ running, the file, resuming


def test_a_sweep_writes_a_parquet_table_and_a_rerun_skips_every_point(tmp_path, designs):
    spec = sw.spec_from_mapping(SMALL)
    ctx = _ctx(spec, designs)
    out = tmp_path / "s.parquet"
    res = sw.run_sweep(spec, ctx, out, workers=0)
    assert (res.ran, res.skipped, len(res.rows)) == (2, 0, 2)
    table = sw.read_table(out)
    assert list(table[0]) == list(sw.COLUMN_NAMES)
    assert table == res.rows
    assert {r["sweep_id"] for r in table} == {ctx.sweep_id}
    assert [r["x_coulomb_n"] for r in table] == [0.0, 10.0]
    assert table[1]["x_coulomb_n_m"] == pytest.approx(10.0 * 0.005 / (2 * math.pi))
    assert all(r["error"] is None and r["fit_x_percent"] > 50 for r in table)
    assert all(r["follows"] is (None if r["path"] == "step" else True) for r in table)  # the run's follow check
    # Nothing else is left beside them: the lock is released, the WAL checkpointed.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.parquet", "s.parquet.sqlite"]
    meta, stored = sw.read_store(tmp_path / "s.parquet.sqlite")  # the database: the same rows, queryable
    assert (meta["sweep_id"], stored) == (ctx.sweep_id, table)
    import sqlite3

    db = sqlite3.connect(tmp_path / "s.parquet.sqlite")
    assert db.execute('SELECT x_coulomb_n FROM rows ORDER BY "index"').fetchall() == [(0.0,), (10.0,)]
    db.close()
    import pyarrow.parquet as pq

    assert pq.read_schema(out).metadata[b"twin_sweep_id"].decode() == ctx.sweep_id
    again = sw.run_sweep(spec, ctx, out, workers=0)
    assert (again.ran, again.skipped) == (0, 2)
    assert again.rows == res.rows


def test_csv_on_request_gives_the_same_rows_exactly(tmp_path, designs):
    spec = sw.spec_from_mapping(SMALL)
    ctx = _ctx(spec, designs)
    a = sw.run_sweep(spec, ctx, tmp_path / "s.csv", workers=0)
    assert sw.read_table(tmp_path / "s.csv") == a.rows
    # rebuilt from the table alone when the database is gone: nothing re-runs, and it says so
    (tmp_path / "s.csv.sqlite").unlink()
    b = sw.run_sweep(spec, ctx, tmp_path / "s.csv", workers=0)
    assert (b.ran, b.skipped) == (0, 2) and b.rows == a.rows
    assert b.notes == [f"the database '{tmp_path / 's.csv.sqlite'}' was missing; rebuilt from the table's 2 finished rows"]


def _legacy_journal(out: Path, sweep_id: str, rows) -> Path:
    """The files twin 0.1 left: the table and its JSONL journal (a header line, one line per row)."""
    journal = out.with_name(out.name + ".journal.jsonl")
    lines = [json.dumps({"twin_sweep": 1, "sweep_id": sweep_id, "spec": {}})] + [json.dumps({"row": r}) for r in rows]
    journal.write_text("\n".join(lines) + "\n")
    return journal


def test_an_earlier_versions_journal_is_migrated_and_a_torn_last_line_runs_again(tmp_path, designs):
    spec = sw.spec_from_mapping(SMALL)
    ctx = _ctx(spec, designs)
    full = sw.run_sweep(spec, ctx, tmp_path / "ref.parquet", workers=0).rows
    out = tmp_path / "s.parquet"
    sw.write_table(out, full[:1], sw.COLUMNS)
    journal = _legacy_journal(out, ctx.sweep_id, full)
    data = journal.read_bytes()
    journal.write_bytes(data[: len(data) - 40])  # killed mid-write of its last line
    res = sw.run_sweep(spec, ctx, out, workers=0)
    assert (res.ran, res.skipped) == (1, 1)
    assert _strip(res.rows) == _strip(full) and _strip(sw.read_table(out)) == _strip(full)
    assert not journal.exists()  # its rows are in the database now
    assert res.notes == [f"moved the 1 finished rows of the journal '{journal}' (an earlier version's) into the "
                         f"database '{tmp_path / 's.parquet.sqlite'}'; its last line, cut short by a kill, was "
                         f"dropped and that point runs again"]


def test_another_sweep_in_the_file_is_refused_unless_forced(tmp_path, designs):
    out = tmp_path / "s.parquet"
    spec = sw.spec_from_mapping(SMALL)
    sw.run_sweep(spec, _ctx(spec, designs), out, workers=0)
    first = sw.read_table(out)
    other = sw.spec_from_mapping({**SMALL, "friction": {"coulomb_n": [0, 10, 20]}})
    with pytest.raises(TwinError, match=r"holds a different sweep \(sweep [0-9a-f]{16}, 2 finished rows in "
                                        r"'.*s\.parquet\.sqlite'; another grid, machine, design model, input file or twin version\); "
                                        r"choose another out=PATH or pass force=True to replace it \(its rows are then "
                                        r"kept aside\)"):
        sw.run_sweep(other, _ctx(other, designs), out, workers=0)
    with pytest.raises(TwinError, match=r"holds a different sweep"):  # another machine, same grid
        sw.run_sweep(spec, _ctx(spec, designs, GantryParams().replace_axis("x", lead_m=0.01)), out, workers=0)
    res = sw.run_sweep(other, _ctx(other, designs), out, workers=0, force=True)
    assert (res.ran, len(sw.read_table(out))) == (3, 3)
    # --force kept the first sweep's rows aside, in a database of their own, and said where.
    (kept,) = tmp_path.glob("s.parquet.kept-*.sqlite")
    assert res.notes == [f"--force started '{out}' over; the 2 finished rows of sweep {first[0]['sweep_id']} "
                         f"found in '{tmp_path / 's.parquet.sqlite'}' are kept in '{kept}'"]
    assert sw.read_store(kept)[1] == first
    (tmp_path / "x.parquet").write_bytes(b"not parquet")
    with pytest.raises(TwinError, match=r"exists and is not a twin sweep table"):
        sw.run_sweep(spec, _ctx(spec, designs), tmp_path / "x.parquet", workers=0)
    with pytest.raises(TwinError, match=r"must end in .parquet or .csv; got '.txt'"):
        sw.run_sweep(spec, _ctx(spec, designs), tmp_path / "x.txt", workers=0)


def test_ctrl_c_keeps_the_finished_rows_in_a_readable_table(tmp_path, designs):
    spec = sw.spec_from_mapping({**SMALL, "friction": {"coulomb_n": [0, 5, 10, 20]}})
    ctx = _ctx(spec, designs)
    out = tmp_path / "s.parquet"

    def interrupt_after_two(done, total, row):
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sw.run_sweep(spec, ctx, out, workers=0, progress=interrupt_after_two, min_write_interval_s=1e9)
    assert [r["x_coulomb_n"] for r in sw.read_table(out)] == [0.0, 5.0]
    res = sw.run_sweep(spec, ctx, out, workers=0)
    assert (res.ran, res.skipped) == (2, 2)
    assert [r["x_coulomb_n"] for r in sw.read_table(out)] == [0.0, 5.0, 10.0, 20.0]


def test_a_second_sweep_cannot_write_the_same_file_at_once(tmp_path):
    out = tmp_path / "s.parquet"
    with sw.SweepStore(out, "a" * 16, {}):
        for force in (False, True):  # --force does not get past a running writer either
            with pytest.raises(TwinError, match=rf"another twin sweep is writing '{out}' \(sweep a{{16}}, process "
                                                rf"{os.getpid()} on .*, started .* UTC\); wait for it to finish or "
                                                rf"choose another out=PATH \(force=True does not stop it\)"):
                sw.SweepStore(out, "b" * 16, {}, force=force)


def test_a_failed_point_is_a_row_with_its_error(tmp_path, designs, monkeypatch):
    spec = sw.spec_from_mapping(SMALL)
    ctx = _ctx(spec, designs)
    import twin.loop.closedloop

    def diverge(*a, **k):
        raise twin.errors.SimulationError("the simulation diverged (test)")

    monkeypatch.setattr(twin.loop.closedloop, "run_closed_loop", diverge)
    res = sw.run_sweep(spec, ctx, tmp_path / "s.parquet", workers=0)
    assert [r["error"] for r in res.rows] == ["the simulation diverged (test)"] * 2
    assert all(r["fit_x_percent"] is None for r in res.rows)


# ------------------------------------------------------------------ physics


@pytest.fixture(scope="module")
def physics(designs, tmp_path_factory):
    spec = sw.spec_from_mapping({"friction": {"coulomb_n": [0, 10, 20]}, "friction_comp": ["off", "on"],
                                 "controller": ["pole-placement", "servo-designed"]})
    out = tmp_path_factory.mktemp("physics") / "p.parquet"
    # Without the nut's drag, so that the sweep's Coulomb 0 is the frictionless machine.
    p = GantryParams().replace_axis("x", nut_drag_torque_n_m=0.0).replace_axis("y", nut_drag_torque_n_m=0.0)
    return spec, sw.run_sweep(spec, _ctx(spec, designs, p), out, workers=0).rows, out


@pytest.mark.parametrize("controller, shrink", [("pole-placement", 0.1), ("servo-designed", 0.7)])
def test_spikes_grow_and_the_fit_falls_with_coulomb_and_compensation_shrinks_the_spikes(physics, controller, shrink):
    _, rows, _ = physics
    off = [r for r in rows if r["controller"] == controller and not r["friction_comp"]]
    on = [r for r in rows if r["controller"] == controller and r["friction_comp"]]
    assert [r["x_coulomb_n"] for r in off] == [r["x_coulomb_n"] for r in on] == [0.0, 10.0, 20.0]
    spike_off = [r["reversal_spike_at_speed_um"] for r in off]
    assert spike_off == sorted(spike_off) and spike_off[-1] - spike_off[0] > 15.0
    assert [r["reversal_spike_max_um"] for r in off] == sorted(r["reversal_spike_max_um"] for r in off)
    for ax in "xy":
        fit = [r[f"fit_{ax}_percent"] for r in off]
        assert fit == sorted(fit, reverse=True) and fit[0] - fit[-1] > 0.3
    assert on[0]["ff_x_v"] == 0.0 and on[-1]["ff_x_v"] > 0.0
    assert on[0] == {**off[0], "friction_comp": True, "point_id": on[0]["point_id"], "index": on[0]["index"],
                     "wall_s": on[0]["wall_s"]}  # no friction, no feed-forward: the same run
    # With 20 N, compensation shrinks the spike at the reversals and brings the fit back to the frictionless one.
    assert on[-1]["reversal_spike_at_speed_um"] < shrink * off[-1]["reversal_spike_at_speed_um"]
    for ax in "xy":
        assert on[-1][f"fit_{ax}_percent"] == pytest.approx(off[0][f"fit_{ax}_percent"], abs=0.05)


def test_plots_are_written_as_pngs(physics, tmp_path):
    from twin.sweep.plots import plot_sweep

    spec, rows, _ = physics
    paths = plot_sweep(rows, spec, tmp_path / "p")
    assert [p.name for p in paths] == ["p_fit.png", "p_spike.png"]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000
    assert plot_sweep([{**r, "error": "failed"} for r in rows], spec, tmp_path / "q") == []  # nothing ran


def test_the_sweep_recording_holds_each_series_against_friction(physics, tmp_path):
    import rerun as rr

    from twin.recording.reader import blueprint_view_names
    from twin.sweep.recording import write_sweep_recording

    _, rows, _ = physics
    path = write_sweep_recording(tmp_path / "s.rrd", rows)
    series = {}
    for chunk in rr.chunk.RrdReader(path).stream():
        if not chunk.is_static and chunk.entity_path.startswith("/sweep/"):
            batch = chunk.to_record_batch()
            series[chunk.entity_path] = (batch.column("coulomb_mN").to_pylist(),
                                         batch.column("Scalars:scalars").to_pylist())
    spike = series["/sweep/spike/pole-placement_uncompensated"]
    assert spike[0] == [0, 10_000, 20_000]  # the x axis: Coulomb friction in mN
    off = [r for r in rows if r["controller"] == "pole-placement" and not r["friction_comp"]]
    assert [v[0] for v in spike[1]] == pytest.approx([r["reversal_spike_at_speed_um"] for r in off])
    assert len(series) == 2 * 2 * 4  # controllers x compensation x (fit X, fit Y, spike, contour error)
    assert {"Fit X (%)", "Reversal spike at speed (µm)", "Sweep"} <= set(blueprint_view_names(path))


def test_summary_shows_friction_at_the_motors(physics):
    spec, rows, _ = physics
    text = sw.summary_text(rows, spec)
    assert "coulomb N -> mN m (X/Y): 0 -> 0 / 0, 10 -> 7.958 / 7.958, 20 -> 15.92 / 15.92" in text
    assert "spike: largest reversal spike at the quadrant crossings passed at speed" in text
    assert len(text.splitlines()) == 2 + len(rows) + 2 + 3


# ------------------------------------------------------------------ executors


@pytest.mark.slow
def test_a_dask_local_cluster_gives_the_local_pools_rows(tmp_path, designs):
    distributed = pytest.importorskip("distributed", reason="Dask distributed is not installed (pip install '.[cluster]')")
    spec = sw.spec_from_mapping({**SMALL, "controller": ["pole-placement", "servo-designed"]})
    ctx = _ctx(spec, designs)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        dask = sw.run_sweep(spec, ctx, tmp_path / "dask.parquet", scheduler=cluster.scheduler_address)
    local = sw.run_sweep(spec, ctx, tmp_path / "local.parquet", workers=2)
    assert dask.executor.startswith("Dask cluster tcp://") and local.executor == "2 local worker processes"
    assert len(dask.rows) == 4
    assert _strip(dask.rows) == _strip(local.rows)
    assert _strip(sw.read_table(tmp_path / "dask.parquet")) == _strip(sw.read_table(tmp_path / "local.parquet"))


def test_an_unreachable_scheduler_is_one_clear_error():
    pytest.importorskip("distributed", reason="Dask distributed is not installed (pip install '.[cluster]')")
    with pytest.raises(TwinError, match=r"cannot connect to the Dask scheduler at 'tcp://127.0.0.1:9'"):
        with sw.executor(scheduler="tcp://127.0.0.1:9", connect_timeout_s=1.0):
            pass


def _journal_rows(path: Path) -> int:
    """Finished rows in a sweep's database (read while the sweep writes it)."""
    try:
        return len(sw.read_store(path)[1])
    except DataError:  # not made yet
        return 0


def _start_sweep(out: Path, coulomb: str, size_mm: str = "2") -> subprocess.Popen:
    cmd = [sys.executable, "-m", "twin", "sweep", "--coulomb-n", coulomb, "--controller", "pole-placement",
           "--size-mm", size_mm, "--workers", "1", "--out", str(out), "--quiet", "--no-plots", "--no-rrd", "--json"]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=out.parent)


def _wait_for_rows(proc: subprocess.Popen, journal: Path, n: int, timeout_s: float = 60.0) -> int:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s and proc.poll() is None:
        k = _journal_rows(journal)
        if k >= n:
            return k
        time.sleep(0.01)
    raise AssertionError(f"the sweep wrote {_journal_rows(journal)} rows, expected {n} (exit {proc.poll()})")


@pytest.mark.slow
def test_killed_and_interrupted_sweeps_lose_nothing_and_a_rerun_completes_them(tmp_path, run_cli):
    # Ten points of about 0.3 s each (circles of 10 mm): the sweep cannot end before the signal, even when the
    # test process waits for the CPU a while (it was seen to, under heavy load, with sixteen 2 mm points).
    n = 10
    coulomb = ",".join(str(v) for v in range(n))
    out = tmp_path / "k.parquet"
    journal = tmp_path / "k.parquet.sqlite"

    proc = _start_sweep(out, coulomb, "10")  # Ctrl-C: exit 130, a table with every finished row
    _wait_for_rows(proc, journal, 2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert b"run the same command again to finish it" in err
    after_int = sw.read_table(out)
    assert 2 <= len(after_int) == _journal_rows(journal) < n

    proc = _start_sweep(out, coulomb, "10")  # SIGKILL: no chance to clean up
    _wait_for_rows(proc, journal, len(after_int) + 2)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)
    killed_at = _journal_rows(journal)
    assert killed_at < n, "the sweep finished before the kill"
    table = sw.read_table(out)  # still a complete, readable file (perhaps a second behind the journal)
    assert len(after_int) <= len(table) <= killed_at

    code, stdout, err = run_cli("sweep", "--coulomb-n", coulomb, "--controller", "pole-placement", "--size-mm", "10",
                                "--workers", "0", "--out", out, "--quiet", "--no-plots", "--no-rrd", "--json")
    assert code == 0, err
    result = json.loads(stdout)
    assert (result["ran"], result["skipped"]) == (n - killed_at, killed_at)
    rows = sw.read_table(out)
    assert [r["index"] for r in rows] == list(range(n))
    assert len({r["point_id"] for r in rows}) == n
    assert [r["x_coulomb_n"] for r in rows] == [float(v) for v in range(n)]
    assert _journal_rows(journal) == n

    # The pieces computed in three processes equal one uninterrupted run.
    code, stdout, err = run_cli("sweep", "--coulomb-n", coulomb, "--controller", "pole-placement", "--size-mm", "10",
                                "--workers", "0", "--out", tmp_path / "ref.parquet", "--quiet", "--no-plots", "--no-rrd",
                                "--json")
    assert code == 0, err
    assert _strip(sw.read_table(tmp_path / "ref.parquet")) == _strip(rows)


# ------------------------------------------------------------------ the command line


def test_sweep_cli_json_text_and_files(run_cli, tmp_path):
    out = tmp_path / "c.parquet"
    args = ("sweep", "--coulomb-n", "0,10", "--x-static-n", "15", "--controller", "pole-placement", "--size-mm", "2",
            "--friction-comp", "off,on", "--workers", "0", "--out", out, "--quiet")
    code, stdout, err = run_cli(*args, "--json")
    assert code == 0, err
    res = json.loads(stdout)
    for key in ("sweep_id", "out", "database", "points", "ran", "skipped", "failed", "executor", "rows", "plots", "spec"):
        assert key in res
    assert (res["points"], res["ran"], res["failed"]) == (4, 4, 0)
    assert res["spec"]["friction"] == {"coulomb_n": [0.0, 10.0], "x": {"static_n": [15.0]}}
    assert [r["x_static_n"] for r in res["rows"]] == [15.0] * 4
    assert [r["y_static_n"] for r in res["rows"]] == [0.0, 10.0, 0.0, 10.0]  # Y: no Stribeck, static = Coulomb
    assert [Path(p).name for p in res["plots"]] == ["c_fit.png", "c_spike.png"]
    assert res["rrd"] == str(tmp_path / "c.rrd") and Path(res["rrd"]).stat().st_size > 0
    assert err == ""  # --quiet: no progress bar
    code, stdout, err = run_cli(*args[:-1])
    assert code == 0, err
    assert "4 points (all already in the file)" in stdout
    assert "Friction at the motors" in stdout and "static N" in stdout


def test_sweep_cli_reads_the_experiment_file_and_flags_override_it(run_cli, tmp_path):
    cfg = tmp_path / "e.toml"
    cfg.write_text('[sweep]\ncontroller = ["lqr-energy"]\nsize_mm = [2]\n[friction]\ncoulomb_n = [0, 5, 10]\n')
    code, stdout, err = run_cli("sweep", "--config", cfg, "--controller", "pole-placement", "--viscous-n-s-m", "0",
                                "--workers", "0", "--out", tmp_path / "e.csv", "--quiet", "--no-plots", "--no-rrd", "--json")
    assert code == 0, err
    res = json.loads(stdout)
    assert res["spec"]["controller"] == ["pole-placement"]
    assert res["spec"]["friction"] == {"coulomb_n": [0.0, 5.0, 10.0], "viscous_n_s_m": [0.0]}
    assert res["plots"] == [] and res["rrd"] is None and len(sw.read_table(tmp_path / "e.csv")) == 3


def test_the_library_call_is_what_the_cli_prints(run_cli, tmp_path):
    spec = sw.spec_from_sources(None, {"controller": ["pole-placement"], "size_mm": [2]}, {"x.coulomb_n": [0, 8]})
    outcome = sw.friction_sweep(spec, GantryParams(), tmp_path / "lib.csv", plots=False, rrd=False, workers=0)
    assert (len(outcome.result.rows), outcome.result.ran, outcome.failed, outcome.rrd) == (2, 2, 0, None)
    assert [r["x_coulomb_n"] for r in outcome.result.rows] == [0.0, 8.0]
    code, stdout, err = run_cli("sweep", "--x-coulomb-n", "0,8", "--controller", "pole-placement", "--size-mm", "2",
                                "--workers", "0", "--out", tmp_path / "cli.csv", "--quiet", "--no-plots", "--no-rrd",
                                "--json")
    assert code == 0, err
    cli = json.loads(stdout)
    assert cli["sweep_id"] == outcome.to_dict()["sweep_id"]
    for mine, theirs in zip(outcome.result.rows, cli["rows"]):  # the same physics, to the last digit
        assert {k: v for k, v in mine.items() if k != "wall_s"} == {k: v for k, v in theirs.items() if k != "wall_s"}
    assert outcome.text().splitlines()[0].startswith(f"Friction sweep {outcome.result.sweep_id}: 2 points (2 run now")
    with pytest.raises(TwinError, match="unknown friction dimension 'z.coulomb_n'"):
        sw.spec_from_sources(None, None, {"z.coulomb_n": [1]})


@pytest.mark.parametrize("argv, message", [
    (["--controller", "pid"], r"unknown controller 'pid' in the sweep; expected one of"),
    (["--coulomb-n", "1,a"], r"argument --coulomb-n: item 2 of '1,a': 'a' is not a number"),
    (["--coulomb-n", ""], r"argument --coulomb-n: expected a comma-separated list; got ''"),
    (["--coulomb-n=-1,2"], r"friction.coulomb_n must be non-negative numbers of N; got -1.0"),
    (["--coulomb-n", "1", "--x-coulomb-n", "2"], r"'coulomb_n' is set for both axes and for X alone"),
    (["--friction-comp", "sometimes"], r"friction_comp must be off/on"),
    (["--workers", "2", "--scheduler", "tcp://h:1"], r"--workers and --scheduler exclude each other"),
    (["--workers", "-1"], r"--workers must be from 0 \(in this process\) to 64; got -1"),
    (["--workers", "500"], r"--workers must be from 0 \(in this process\) to 64; got 500"),
    (["--out", "x.json"], r"must end in .parquet or .csv; got '.json'"),
    (["--config", "missing.toml"], r"experiment file 'missing.toml' not found"),
])
def test_sweep_cli_refuses_bad_input_in_one_line(run_cli, argv, message, tmp_path, monkeypatch):
    import re

    monkeypatch.chdir(tmp_path)
    code, stdout, err = run_cli("sweep", *argv)
    assert code == 2 and stdout == ""
    assert err.count("\n") == 1 and err.startswith("twin: error: ")
    assert re.search(message, err), err


def test_sweep_cli_refuses_a_bad_experiment_key(run_cli, tmp_path):
    cfg = tmp_path / "e.toml"
    cfg.write_text("[sweep]\ncontroler = ['lqr-energy']\n")
    code, _, err = run_cli("sweep", "--config", cfg)
    assert code == 2
    assert f"unknown key 'controler' in experiment file '{cfg}'; expected one of" in err


def test_a_plot_path_that_is_a_folder_is_refused_before_any_point_runs(run_cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s_fit.png").mkdir()
    code, out, err = run_cli("sweep", "--coulomb-n", "0", "--controller", "pole-placement", "--size-mm", "2",
                             "--workers", "0", "--out", "s.parquet", "--no-rrd", "--quiet", "--json")
    assert code == 2 and out == ""
    assert err.strip() == "twin: error: plot 's_fit.png' is a folder; expected a file path"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s_fit.png"]


# ------------------------------------------------------------------ the store: damaged files, owned outputs


def test_a_corrupt_database_is_refused_or_with_force_set_aside_never_deleted(tmp_path, designs):
    spec = sw.spec_from_mapping({**SMALL, "friction": {"coulomb_n": [0]}})
    ctx = _ctx(spec, designs)
    out = tmp_path / "s.csv"
    (tmp_path / "s.csv.sqlite").write_bytes(b"SQLite format 3\x00" + b"\x07" * 4000)  # a damaged header page
    with pytest.raises(TwinError, match=r"the sweep database '.*s\.csv\.sqlite' is not a readable SQLite database "
                                        r"\(.*\); move it away, choose another out=PATH, or pass force=True"):
        sw.run_sweep(spec, ctx, out, workers=0)
    res = sw.run_sweep(spec, ctx, out, workers=0, force=True)
    (aside,) = tmp_path.glob("s.csv.sqlite.corrupt-*")
    assert aside.read_bytes()[:16] == b"SQLite format 3\x00"  # kept as it was
    assert res.notes == [f"'{tmp_path / 's.csv.sqlite'}' is not a readable SQLite database (file is not a database); "
                         f"--force set it aside as '{aside}' and started over"]
    assert len(sw.read_table(out)) == 1


def test_a_table_changed_under_an_intact_database_is_rewritten_from_it(tmp_path, designs):
    spec = sw.spec_from_mapping(SMALL)
    ctx = _ctx(spec, designs)
    out = tmp_path / "s.csv"
    rows = sw.run_sweep(spec, ctx, out, workers=0).rows
    text = out.read_text()
    out.write_text(text[: len(text) // 2])  # cut mid-row
    res = sw.run_sweep(spec, ctx, out, workers=0)
    assert (res.ran, sw.read_table(out)) == (0, rows)
    assert res.notes == [f"the table '{out}' had changed since this sweep wrote it (cut short, edited or replaced); "
                         f"it is rewritten from the database '{out}.sqlite'"]


def test_a_one_value_grid_is_plotted_and_recorded_and_resumes(run_cli, tmp_path, monkeypatch):
    # Before: the point ran, then the recording refused ("no friction column to plot against"), and so did every re-run.
    monkeypatch.chdir(tmp_path)
    args = ("sweep", "--coulomb-n", "10", "--controller", "pole-placement", "--size-mm", "2", "--workers", "0",
            "--out", "one.csv", "--quiet", "--json")
    code, stdout, err = run_cli(*args)
    assert code == 0, err
    res = json.loads(stdout)
    assert res["plots"] == ["one_fit.png", "one_spike.png"] and res["rrd"] == "one.rrd"
    assert (tmp_path / "one_fit.png").read_bytes()[:4] == b"\x89PNG"
    stamp = (tmp_path / "one.rrd").stat().st_mtime_ns
    code, stdout, err = run_cli(*args)  # its own files: rewritten without --force
    assert code == 0, err
    assert (json.loads(stdout)["skipped"], json.loads(stdout)["rrd"]) == (1, "one.rrd")
    assert (tmp_path / "one.rrd").stat().st_mtime_ns >= stamp


def test_the_sweeps_own_plots_are_rewritten_and_anyone_elses_are_refused(tmp_path, designs):
    spec = sw.spec_from_mapping(SMALL)
    ctx = _ctx(spec, designs)
    out = tmp_path / "s.csv"
    res = sw.run_sweep(spec, ctx, out, workers=0, plots=True, rrd=tmp_path / "s.rrd")
    assert [p.name for p in res.written] == ["s_fit.png", "s_spike.png", "s.rrd"]
    again = sw.run_sweep(spec, ctx, out, workers=0, plots=True, rrd=tmp_path / "s.rrd")  # resume: its own files
    assert [p.name for p in again.written] == ["s_fit.png", "s_spike.png", "s.rrd"]
    (tmp_path / "s_fit.png").write_bytes(b"replaced by hand")  # no longer the sweep's file
    before = _file_state(tmp_path)
    with pytest.raises(TwinError, match=r"plot '.*s_fit\.png' already exists and this sweep did not write it"):
        sw.run_sweep(spec, ctx, out, workers=0, plots=True)
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(TwinError, match=r"recording '.*notes\.txt' already exists and this sweep did not write it"):
        sw.run_sweep(spec, ctx, out, workers=0, rrd=tmp_path / "notes.txt")
    assert _file_state(tmp_path) == {**before, "notes.txt": b"mine"}


def _file_state(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


@pytest.mark.slow
def test_force_waits_for_no_one_and_never_loses_a_running_or_finished_sweeps_rows(tmp_path, run_cli, monkeypatch):
    # Before: --force was let through the lock beside a running sweep A; A could not resume, and re-running B
    # rewrote the table to B's one row: A's finished rows were gone.
    monkeypatch.chdir(tmp_path)
    coulomb_a = ",".join(str(v) for v in range(20))
    out = tmp_path / "s.csv"
    a = _start_sweep(out, coulomb_a)
    _wait_for_rows(a, tmp_path / "s.csv.sqlite", 2)
    b = ("sweep", "--coulomb-n", "3", "--controller", "pole-placement", "--size-mm", "2", "--workers", "0",
         "--out", "s.csv", "--quiet", "--no-plots", "--no-rrd", "--json")
    code, stdout, err = run_cli(*b, "--force")
    assert (code, stdout) == (2, "") and err.count("\n") == 1
    assert re.match(rf"twin: error: another twin sweep is writing 's\.csv' \(sweep [0-9a-f]{{16}}, process {a.pid} on ",
                    err), err
    os.kill(a.pid, signal.SIGKILL)
    a.communicate(timeout=60)
    rows_a = sw.read_store(tmp_path / "s.csv.sqlite")[1]
    assert 2 <= len(rows_a) < 20
    code, stdout, err = run_cli(*b, "--force")  # now it may start over: A's rows are kept aside, and it says so
    assert code == 0, err
    (kept,) = tmp_path.glob("s.csv.kept-*.sqlite")
    assert err == (f"twin: note: --force started 's.csv' over; the {len(rows_a)} finished rows of sweep "
                   f"{rows_a[0]['sweep_id']} found in 's.csv.sqlite' are kept in '{kept.name}'\n")
    assert sw.read_store(kept)[1] == rows_a
    assert json.loads(stdout)["notes"] == [err.removeprefix("twin: note: ").strip()]
    a_args = ("sweep", "--coulomb-n", coulomb_a, "--controller", "pole-placement", "--size-mm", "2", "--workers", "0",
              "--out", "s.csv", "--quiet", "--no-plots", "--no-rrd", "--json")
    code, _, err = run_cli(*a_args)  # B's finished row is not overwritten unasked either
    assert code == 2 and "holds a different sweep" in err
    code, stdout, err = run_cli(*a_args, "--force")
    assert code == 0, err
    final = sw.read_table(out)
    assert len(final) == 20 and _strip(rows_a) == _strip([r for r in final if r["point_id"] in
                                                          {k["point_id"] for k in rows_a}])
    assert len(list(tmp_path.glob("s.csv.kept-*.sqlite"))) == 2  # A's first rows and B's row, both kept
