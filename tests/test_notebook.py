"""examples/quickstart.ipynb runs as it stands, top to bottom, in a fresh kernel (nbclient), with its plots inline.

The notebook's own numbers are checked against the paper (the identified
constants) and against what the same calls give here (the runs), so a
notebook that ran but said something else would fail too.
"""

import re

import pytest
from conftest import ROOT

import twin

nbformat = pytest.importorskip("nbformat", reason="the test extra installs nbformat and nbclient")
nbclient = pytest.importorskip("nbclient", reason="the test extra installs nbformat and nbclient")

NOTEBOOK = ROOT / "examples" / "quickstart.ipynb"


@pytest.fixture(scope="module")
def executed():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert not any(c.get("outputs") for c in nb.cells if c.cell_type == "code"), "the notebook is stored without outputs"
    nbclient.NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(ROOT)}}).execute()
    return nb


def _text(nb) -> str:
    return "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs
                   if o.output_type == "stream" and o.name == "stdout")


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # the Jupyter machinery's own (zmq, jupyter_core paths)
def test_the_notebook_runs_and_says_what_the_api_says(executed):
    outputs = [o for c in executed.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    images = [o for o in outputs if o.output_type == "display_data" and "image/png" in o.data]
    assert len(images) == 3  # the tracking errors, the ballbar's polar plot, the part
    text = _text(executed)
    k_x, k_y = map(float, re.search(r"K_M = ([\d.]+) / ([\d.]+) rad/s/V", text).groups())
    assert k_x == pytest.approx(25.80, rel=0.03) and k_y == pytest.approx(24.92, rel=0.03)  # the paper's eq. 16
    fit_x, fit_y = map(float, re.search(r"pole-placement: fit X ([\d.]+) %, Y ([\d.]+) %", text).groups())
    assert 85 < fit_x < 100 and 85 < fit_y < 100
    # The ballbar block printed is the API's own text for the same test.
    bb = twin.ballbar(twin.Machine(), "servo-designed", radius_mm=20, feeds_mm_s=(50,))
    assert bb.text() in text
