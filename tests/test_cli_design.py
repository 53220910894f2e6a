"""`twin design` on the command line: the contract's keys, the paper's numbers, refusals."""

import json
import re

import numpy as np
import pytest


def test_design_json_has_the_contract_keys_and_the_papers_gains(run_cli):
    code, out, err = run_cli("design", "--json")
    assert code == 0, err
    res = json.loads(out)
    assert {"pole_placement", "lqr_energy", "lqr_modified", "servo"} <= set(res)
    assert {"K", "F", "poles"} <= set(res["pole_placement"])
    assert {"Q", "R", "K", "N"} <= set(res["lqr_energy"]) and {"Q", "R", "K", "N"} <= set(res["lqr_modified"])
    for ax in ("x", "y"):
        assert {"P_GAIN", "I_GAIN", "D_GAIN", "OV_GAIN", "VFF_GAIN"} <= set(res["servo"][ax])
    K = np.array(res["pole_placement"]["K"])
    np.testing.assert_allclose(K, [[0.1510, 9.1107, -0.0013, -0.1110], [-0.0017, -0.1019, 0.0513, 4.3888]], atol=1e-4)
    np.testing.assert_allclose(np.array(res["lqr_energy"]["N"]), [[0.0071, -0.0001], [0.0001, 0.0071]], atol=1e-4)


def test_custom_poles_and_weights(run_cli):
    code, out, err = run_cli("design", "--json", "--poles=-50,-60,-70,-90", "--q", "1,2,3,4", "--r", "1,1")
    assert code == 0, err
    res = json.loads(out)
    poles = sorted(p[0] for p in res["pole_placement"]["closed_loop_poles"])
    np.testing.assert_allclose(poles, [-90, -70, -60, -50], rtol=1e-6)
    assert np.allclose(np.diag(res["lqr_custom"]["Q"]), [1, 2, 3, 4])


def test_design_table_shows_the_papers_printed_values(run_cli):
    code, out, err = run_cli("design")
    assert code == 0
    assert "paper (eq. 20)" in out and "0.513" in out and "copy of eqs. 37-38" in out


@pytest.mark.parametrize(
    "argv,message",
    [
        (["--poles=-80,-80,-80,-120"], r"pole -80 is repeated 3 times but rank\(B\) is 2"),
        (["--poles=-80,-80"], r"--poles got a list \[-80.0, -80.0\]; expected None or a sequence of 4.* \(it holds 2\)"),
        (["--q", "1,2,3"], r"--q takes 4 diagonal entries or 16 entries row by row; got 3"),
        (["--q", "1,2,3,4"], r"--q and --r must be given together"),
        (["--q=-1,1,1,1", "--r", "1,1"], r"positive semi-definite"),
        (["--q", "1,1,1,1", "--r", "0,1"], r"positive definite"),
        (["--poles", "a,b"], r"argument --poles: item 1 of 'a,b': 'a' is not a number"),
        (["--model", "nope.json"], r"nope.json"),
    ],
    ids=["pole-multiplicity", "pole-count", "q-shape", "q-without-r", "q-not-psd", "r-not-pd", "poles-text", "missing-model"],
)
def test_design_bad_input_is_one_line_exit_2(run_cli, argv, message):
    code, out, err = run_cli("design", "--json", *argv)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("twin: error: ")
    assert re.search(message, lines[0]), lines[0]
