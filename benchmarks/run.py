"""Performance of the twin, each comparison measured in one run on this machine.

    python benchmarks/run.py            # a table
    python benchmarks/run.py --json     # one JSON object
    python benchmarks/run.py --quick    # skip the 1,000-point sweep (RSS growth)

Keys (issue 8):

- ``closed_loop_vs_limit``: physics steps per second of a closed-loop run
  (``run_closed_loop``, pole-placement, circle R = 1 cm, default rates) over
  the bare limit on the same compiled model, ``mujoco.rollout`` on one thread
  with the same number of steps and the same commands (``Twin.ctrl_matrix``),
  open loop. Also against a plain ``mj_step(m, d, 10)`` loop in Python. The
  run's metrics (``run_summary``) are timed apart.
- ``vs_scipy``: equal model, equal accuracy. The rigid-screw default machine
  (``rigid_screw = true``, noise-free encoders) on the twin and on the SciPy
  peer (``benchmarks/scipy_twin.py``: the same first-order drives, viscous
  and *sticking* Coulomb friction, ``solve_ivp`` between servo ticks with an
  event at each speed zero crossing), each at the setting that brings its
  path within ``TARGET_UM`` (1 um) of one common fine reference, the twin at
  a tenth of the default step (10 us): the twin at the largest step T/n, the
  peer at the fastest solver and loosest tolerance; then timed interleaved,
  best of 5. ``ratio`` = SciPy / twin seconds. The compliant twin (the
  default machine, whose axial modes the peer does not model) is brought to
  the same accuracy against its own run at 10 us and timed beside it.
- ``reproduce_s`` and its split (identification, design, runs, recording).
- ``sweep_points_per_s`` at 1 and 2 workers and their ratio (the issue-7
  grid, 48 runs, through the sweep library with a fresh pool each; best of
  three interleaved runs of each), wall to wall and steady (once the first
  row arrived: without the pool's start-up).
- ``peak_rss_mb`` of ``twin reproduce`` and of a 100- and a 1,000-point sweep.
- ``rtf``: simulated seconds per wall second of one closed-loop run (and
  with its metrics).

Timings are best-of-N wall times; other load on the two cores skews them
(the load average is printed).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# The sweep's spawned workers import this module before anything else (multiprocessing's spawn runs the
# main module again): what it imports at its top they import too, so it is kept light (no SciPy, no
# twin.api), and MuJoCo's GL setup, which no benchmark uses, is left out as the twin's own workers do.
os.environ.setdefault("MUJOCO_GL", "disable")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from mujoco import rollout  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from twin.loop.closedloop import run_closed_loop  # noqa: E402
from twin.loop.registry import Design  # noqa: E402
from twin.loop.results import run_summary  # noqa: E402
from twin.machine.params import GantryParams  # noqa: E402
from twin.machine.sim import Twin  # noqa: E402
from twin.paths.spec import build_path  # noqa: E402


def run_one(params, designs, name, path, twin=None):
    """One closed-loop run and its summary (metrics), as ``twin run`` computes them."""
    traj = run_closed_loop(params, designs.controller(name).runtime(params), path, name=name, twin=twin)
    return traj, run_summary(path, traj)


def _best(f, repeat=3):
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t0)
    return best, out


def closed_loop_vs_limit(params, designs, repeat=15):
    path = build_path(params, "circle", 10.0)
    tw = Twin(params, seed=0)
    runtime = designs.controller("pole-placement").runtime(params)

    def closed_loop():  # the loop itself; the run's metrics are timed apart (summary_s)
        return run_closed_loop(params, runtime, path, name="pole-placement", twin=tw)

    traj = closed_loop()
    nstep = params.sim.steps_per_tick
    steps = path.n_samples * nstep
    m = tw.model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.zeros(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state0, spec)
    S = tw.ctrl_matrix  # the commands to every actuator (own loops and cross-feeds)
    ctrl = np.repeat(traj.u_v @ S.T, nstep, axis=0)[None]
    ctrl_rows = traj.u_v @ S.T

    def plain():
        mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
        for c in ctrl_rows:
            d.ctrl[:] = c
            mujoco.mj_step(m, d, nstep)

    # Interleaved, best of each: the three see the same load on the cores.
    best = {"cl": float("inf"), "ro": float("inf"), "pl": float("inf")}
    for _ in range(repeat):
        for key, f in (("cl", closed_loop), ("ro", lambda: rollout.rollout(m, d, state0[None], ctrl)), ("pl", plain)):
            t0 = time.perf_counter()
            f()
            best[key] = min(best[key], time.perf_counter() - t0)
    t_cl, t_ro, t_pl = best["cl"], best["ro"], best["pl"]
    t_sum, _ = _best(lambda: run_summary(path, traj), 5)
    return {
        "ratio": t_ro / t_cl,
        "ratio_vs_python_mj_step_loop": t_pl / t_cl,
        "closed_loop_steps_per_s": steps / t_cl,
        "rollout_steps_per_s": steps / t_ro,
        "python_mj_step_loop_steps_per_s": steps / t_pl,
        "physics_steps": steps,
        "rtf": path.duration_s / t_cl,
        "closed_loop_s": t_cl,
        "summary_s": t_sum,
        "rtf_with_summary": path.duration_s / (t_cl + t_sum),
    }


def _with_timestep(p, h):
    import dataclasses

    return dataclasses.replace(p, sim=dataclasses.replace(p.sim, timestep_s=h))


def _machine(rigid: bool):
    """The default machine without encoder noise (the peer's encoders are noise-free), rigid screws or not."""
    from twin.machine.params import params_from_dict

    axis = {"encoder_noise_counts": 0.0, **({"rigid_screw": True} if rigid else {})}
    return params_from_dict({"x": dict(axis), "y": dict(axis)})


TARGET_UM = 1.0  # the accuracy both are brought to: max path error against the common fine reference
TWIN_STEPS_PER_TICK = (1, 2, 4, 5, 8, 10, 20)  # the steps that divide the 1 ms servo period (h = T / n)
PEER_SOLVERS = [(m, rtol) for m in ("RK45", "DOP853", "LSODA") for rtol in (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)]


def vs_scipy(params, designs, target_um: float = TARGET_UM):
    """Twin and SciPy peer on the same rigid-screw model, each at the setting that brings it to ``target_um``.

    The common reference is the twin at a tenth of the default step (h = 10 us). The twin takes the
    largest physics step T/n whose path stays within ``target_um`` of it; the peer the fastest
    (solver, rtol) that does (atol = rtol x 1e-3 rad). Both are then timed interleaved, best of 5.
    The compliant twin is measured the same way against its own fine run, and timed against the same
    peer (which has no compliance: the rigid model is the equal-model comparison).
    """
    from scipy_twin import run_scipy_twin  # here, not at the top: the sweep's spawned workers import this module

    um = lambda a, b: float(np.max(np.abs(a - b))) * 1e6  # noqa: E731
    out = {"target_um": target_um}
    for label, rigid in (("rigid", True), ("compliant", False)):
        p = _machine(rigid)
        des = Design.of(None, p)
        path = build_path(p, "circle", 10.0)
        T = p.sim.servo_period_s
        fine_p = _with_timestep(p, 1e-5)
        fine = run_one(fine_p, des, "pole-placement", path)[0].xy_m
        twin_errors = {}
        for n in TWIN_STEPS_PER_TICK:
            try:
                twin_errors[n] = um(run_one(_with_timestep(p, T / n), des, "pole-placement", path)[0].xy_m, fine)
            except Exception:  # a step the machine refuses (under-resolved mode) or that diverges
                continue
        n_ok = min((n for n, e in twin_errors.items() if e <= target_um), default=max(twin_errors))
        twin_p = _with_timestep(p, T / n_ok)
        entry = {"twin_step_s": T / n_ok, "twin_error_um": twin_errors[n_ok],
                 "twin_errors_um": {f"{T / n:g}": e for n, e in sorted(twin_errors.items())}}
        if rigid:
            ctrl = des.controller("pole-placement").runtime(p)
            peer_errors = {}
            for method, rtol in PEER_SOLVERS:
                xy = run_scipy_twin(p, ctrl, path, method=method, rtol=rtol, atol=rtol * 1e-3)
                peer_errors[(method, rtol)] = um(xy, fine)
            # per solver the loosest tolerance that meets the target; of those, the fastest (best of 3)
            loosest = {}
            for (m_, r_), e in peer_errors.items():
                if e <= target_um and r_ > loosest.get(m_, 0.0):
                    loosest[m_] = r_
            candidates = list(loosest.items()) or [min(peer_errors, key=peer_errors.get)]
            timed = {c: _best(lambda c=c: run_scipy_twin(p, ctrl, path, method=c[0], rtol=c[1], atol=c[1] * 1e-3),
                              3)[0] for c in candidates}
            method, rtol = min(timed, key=timed.get)
            entry.update({"scipy_solver": method, "scipy_rtol": rtol, "scipy_atol_rad": rtol * 1e-3,
                          "scipy_error_um": peer_errors[(method, rtol)],
                          "scipy_errors_um": {f"{m_} rtol={r_:g}": e for (m_, r_), e in peer_errors.items()},
                          "scipy_candidates_s": {f"{m_} rtol={r_:g}": t for (m_, r_), t in timed.items()}})
        best = {"twin": float("inf"), "scipy": float("inf")}
        for _ in range(5):  # interleaved: both see the same load
            t0 = time.perf_counter()
            run_one(twin_p, des, "pole-placement", path)
            best["twin"] = min(best["twin"], time.perf_counter() - t0)
            if rigid:
                t0 = time.perf_counter()
                run_scipy_twin(p, ctrl, path, method=method, rtol=rtol, atol=rtol * 1e-3)
                best["scipy"] = min(best["scipy"], time.perf_counter() - t0)
        entry["twin_s"] = best["twin"]
        if rigid:
            entry["scipy_s"] = best["scipy"]
            out["scipy_s"] = best["scipy"]
            # The trade-off: the peer's time over the twin's at every step it ran, beside that step's error.
            entry["ratio_by_step"] = {
                f"{T / n:g}": {"error_um": twin_errors[n],
                               "ratio": best["scipy"] / _best(lambda n=n: run_one(_with_timestep(p, T / n), des,
                                                                                  "pole-placement", path), 3)[0]}
                for n in sorted(twin_errors)}
        out[label] = entry
    out["ratio"] = out["scipy_s"] / out["rigid"]["twin_s"]  # equal model, equal accuracy
    out["ratio_compliant_twin"] = out["scipy_s"] / out["compliant"]["twin_s"]  # the compliant twin vs the rigid peer
    return out


def reproduce_split(params):
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        from twin.api import Machine
        from twin.paper.table1 import reproduce

        res = reproduce(Machine(params), seed=0, record_dir=tmp).to_dict()
    total = time.perf_counter() - t0
    return total, res["timing_s"]


def _twin_cmd(*args):
    return [sys.executable, "-m", "twin", *args]


def _peak_rss_mb(cmd):
    """Peak resident memory (MB) of ``cmd`` and everything it waited for, measured from a wrapper."""
    code = (
        "import resource, subprocess, sys, json;"
        f"r = subprocess.run({cmd!r}, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL);"
        "print(json.dumps([r.returncode, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss]))"
    )
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    rc, kb = json.loads(out)
    if rc != 0:
        raise RuntimeError(f"{cmd} exited {rc}")
    return kb / 1024.0, time.perf_counter() - t0


def sweep_grid(points: int):
    """Coulomb × viscous lists giving ``points`` runs with 2 controllers (cheap step paths)."""
    n_c = {100: 5, 1000: 25}[points]
    n_v = points // (2 * n_c)
    coulomb = ",".join(f"{v:g}" for v in np.linspace(0, 20, n_c))
    viscous = ",".join(f"{v:g}" for v in np.linspace(0, 40, n_v))
    return ["--coulomb-n", coulomb, "--viscous-n-s-m", viscous, "--controller", "pole-placement,servo-designed",
            "--path", "step", "--size-mm", "1"]


def sweep_speed(tmp: Path, params):
    """The issue's 48-point grid through the sweep library, 1 and 2 workers (pool start-up included).

    ``ratio`` is of the wall times (each a fresh pool: the spawn, the workers' imports and the shutdown are
    in it); ``ratio_steady`` of the rates once the first row arrived (the rows after the first over the time
    since it, by the progress callback's clock), what a pool kept across a study's chunks sees.
    """
    from sweep_scaling import GRID

    from twin import sweep as sw

    spec = sw.spec_from_mapping(GRID)
    ctx = sw.prepare_context(spec, params, sw.prepare_designs(params, spec.controller))
    best = {1: float("inf"), 2: float("inf")}
    steady = {1: 0.0, 2: 0.0}
    for k in range(3):  # interleaved, best of three each: a drift of the machine's speed hits both alike
        for w in (1, 2):
            folder = tmp / f"sweep{k}"
            folder.mkdir(exist_ok=True)
            rows: list[float] = []
            t0 = time.perf_counter()
            sw.run_sweep(spec, ctx, folder / f"w{w}.parquet", workers=w,
                         progress=lambda done, total, row: rows.append(time.perf_counter()) if row else None)
            best[w] = min(best[w], time.perf_counter() - t0)
            steady[w] = max(steady[w], (len(rows) - 1) / (rows[-1] - rows[0]))
    t1, t2 = best[1], best[2]
    n = spec.n_points
    return {"workers_1": n / t1, "workers_2": n / t2, "ratio": t1 / t2, "points": n,
            "steady_workers_1": steady[1], "steady_workers_2": steady[2], "ratio_steady": steady[2] / steady[1]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="skip the 1,000-point sweep")
    args = ap.parse_args(argv)
    mujoco.set_mju_user_warning(lambda m: None)

    params = GantryParams()
    designs = Design.of(None, params)
    res = {"machine": {"nproc": os.cpu_count(), "cpu": _cpu(), "loadavg_1min": os.getloadavg()[0],
                       "date": time.strftime("%Y-%m-%d")}}
    runs = [closed_loop_vs_limit(params, designs) for _ in range(5)]  # five interleaved best-of-15 measurements
    ratios = sorted(r["ratio"] for r in runs)
    res["closed_loop_vs_limit"] = {**sorted(runs, key=lambda r: r["ratio"])[2], "ratio": ratios[2],
                                   "ratios_of_five": ratios}
    res["rtf"] = res["closed_loop_vs_limit"]["rtf"]
    res["vs_scipy"] = vs_scipy(params, designs)
    total, split = reproduce_split(params)
    res["reproduce_s"] = total
    res["reproduce_split_s"] = split
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        res["sweep_points_per_s"] = sweep_speed(tmp, params)
        rss = {}
        rss["reproduce"], _ = _peak_rss_mb(_twin_cmd("reproduce", "--out", str(tmp / "rep"), "--quiet", "--json"))
        for n in (100,) if args.quick else (100, 1000):
            rss[f"sweep_{n}"], secs = _peak_rss_mb(_twin_cmd("sweep", *sweep_grid(n), "--workers", "1", "--out",
                                                             str(tmp / f"mem{n}.parquet"), "--no-plots", "--no-rrd",
                                                             "--quiet", "--json"))
            rss[f"sweep_{n}_s"] = secs
        if "sweep_1000" in rss:
            rss["sweep_growth_1000_over_100"] = rss["sweep_1000"] / rss["sweep_100"]
        res["peak_rss_mb"] = rss
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        _table(res)
    return 0


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


def _table(res) -> None:
    c, s, w, r = res["closed_loop_vs_limit"], res["vs_scipy"], res["sweep_points_per_s"], res["peak_rss_mb"]
    m = res["machine"]
    print(f"machine: {m['nproc']} cores, {m['cpu']}, load {m['loadavg_1min']:.2f}, {m['date']}")
    rows = [
        ("closed_loop_vs_limit (goal >= 0.95)", f"{c['ratio']:.2f}", f"median of five ({c['ratios_of_five'][0]:.2f}-{c['ratios_of_five'][-1]:.2f}); {c['closed_loop_steps_per_s']:.3g} vs {c['rollout_steps_per_s']:.3g} steps/s (rollout)"),
        ("  vs a Python mj_step loop", f"{c['ratio_vs_python_mj_step_loop']:.2f}", f"{c['python_mj_step_loop_steps_per_s']:.3g} steps/s"),
        ("vs_scipy rigid (goal >= 10)", f"{s['ratio']:.1f}", f"twin {s['rigid']['twin_s']:.3f} s at h = {s['rigid']['twin_step_s'] * 1e3:g} ms ({s['rigid']['twin_error_um']:.2f} um), SciPy {s['scipy_s']:.3f} s with {s['rigid']['scipy_solver']} rtol {s['rigid']['scipy_rtol']:g} ({s['rigid']['scipy_error_um']:.2f} um); target {s['target_um']:g} um vs the twin at 10 us"),
        ("vs_scipy rigid by step", "", ", ".join(f"h = {float(h) * 1e3:g} ms: {v['ratio']:.1f}x at {v['error_um']:.2f} um"
                                                 for h, v in s["rigid"]["ratio_by_step"].items())),
        ("  the compliant twin vs that peer", f"{s['ratio_compliant_twin']:.1f}", f"twin {s['compliant']['twin_s']:.3f} s at h = {s['compliant']['twin_step_s'] * 1e3:g} ms ({s['compliant']['twin_error_um']:.2f} um vs its own run at 10 us)"),
        ("reproduce_s", f"{res['reproduce_s']:.1f}", ", ".join(f"{k} {v:.1f}" for k, v in res["reproduce_split_s"].items())),
        ("sweep_points_per_s 1 / 2 workers", f"{w['workers_1']:.2f} / {w['workers_2']:.2f}", f"ratio {w['ratio']:.2f} wall, {w['ratio_steady']:.2f} steady (goal >= 1.8)"),
        ("peak_rss_mb reproduce", f"{r['reproduce']:.0f}", ""),
        ("peak_rss_mb sweep 100 / 1000", f"{r['sweep_100']:.0f} / {r.get('sweep_1000', float('nan')):.0f}",
         f"growth {r.get('sweep_growth_1000_over_100', float('nan')):.2f}"),
        ("rtf (goal >= 10)", f"{res['rtf']:.1f}", f"simulated s per wall s; {c['rtf_with_summary']:.1f} with the run's metrics ({c['summary_s'] * 1e3:.0f} ms)"),
    ]
    for name, val, note in rows:
        print(f"{name:<38}{val:>14}   {note}")


if __name__ == "__main__":
    sys.exit(main())
