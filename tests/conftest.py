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
    """
    if hasattr(config, "workerinput"):  # a pytest-xdist worker: the controller has compiled already
        return
    import compileall

    for folder in ("twin", "controllers", "models", "tests"):
        compileall.compile_dir(ROOT / folder, quiet=2, workers=1)


@pytest.fixture
def run_cli(capsys):
    """Run ``twin`` in-process; return (exit code, stdout, stderr)."""
    from twin.cli import main

    def run(*argv):
        code = main([str(a) for a in argv])
        out, err = capsys.readouterr()
        return code, out, err

    return run
