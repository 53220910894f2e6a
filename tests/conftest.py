import gc
import os
from pathlib import Path

import pytest
from hypothesis import settings

# Property tests draw the same examples on every run (CI cannot fail on a change that did not cause it);
# TWIN_HYPOTHESIS=wide searches afresh with more examples (a find is kept as an explicit @example).
settings.register_profile("default", derandomize=True, database=None)
settings.register_profile("wide", derandomize=False, max_examples=2000)
settings.load_profile(os.environ.get("TWIN_HYPOTHESIS", "default"))

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples" / "params"
OTHER_MACHINES = sorted(EXAMPLES.glob("*.toml"))


def _states_k_m_t_m(path: Path) -> bool:
    import tomllib

    data = tomllib.loads(path.read_text())
    return all("K_M" in data.get(ax, {}) or "drive_mode" not in data.get(ax, {}) for ax in ("x", "y"))


STATED_MODEL_MACHINES = [p for p in OTHER_MACHINES if _states_k_m_t_m(p)]
"""The example machines that state K_M and T_M (the others state their drives' constants)."""


def pytest_configure(config):
    """Compile the tree's sources once, before the workers start.

    Many tests start processes that import the twin from this tree: ``python -m twin`` runs, sweep and study
    pool workers (spawned), the notebook's kernel. Where Python does not write bytecode itself (for example
    ``PYTHONDONTWRITEBYTECODE=1``, as on CI machines), each of them compiled every module it imports again:
    about 0.15 s per process, a minute of the suite's CPU time.

    One BLAS thread per process: the two workers already fill the two cores, and OpenBLAS's own threads,
    spinning beside the other worker's, made the linear algebra of the fits (ballbar diagnosis, calibration,
    identification) slower, not faster (the suite took 148 s with one thread against 168 s with the default).
    Set before the workers start, so that they, and every process they start, inherit it.
    """
    if hasattr(config, "workerinput"):  # a pytest-xdist worker: the controller has compiled already
        return
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    import compileall

    for folder in ("twin", "controllers", "models", "tests"):
        compileall.compile_dir(ROOT / folder, quiet=2, workers=1)


LONG_FILES = ("test_viewer.py", "test_gsa_cli.py", "test_faults.py", "test_measured.py", "test_sweep.py",
              "test_bad_input.py", "test_properties.py", "test_interpretations.py", "test_reproduce.py")
"""The files that take longest (10-25 s each), run first: the two workers take whole files in the order
collected, and a long file begun last kept one worker busy for 10 s after the other had finished."""


def pytest_collection_modifyitems(session, config, items):
    rank = {name: i for i, name in enumerate(LONG_FILES)}
    items.sort(key=lambda item: rank.get(item.path.name, len(LONG_FILES)))  # stable: the rest keep their order


def pytest_collection_finish(session):
    """Keep what collection made (the modules, the test items) out of the garbage collector's scans.

    It lives for the whole session, and each full collection scanned it again: about 6 s of each worker's
    time, in a process of some 330,000 objects. Collections also run ten times less often (every 7,000 new
    container objects rather than 700): the tests make many short-lived arrays and lists.
    """
    gc.freeze()
    gc.set_threshold(7000, 10, 10)


@pytest.fixture
def run_cli(capsys):
    """Run ``twin`` in-process; return (exit code, stdout, stderr)."""
    from twin.cli import main

    def run(*argv):
        code = main([str(a) for a in argv])
        out, err = capsys.readouterr()
        return code, out, err

    return run
