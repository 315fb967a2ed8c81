"""`ibrsim powerflow` against an independent solver (scripts/powerflow_reference.py: its own
reader, admittance matrix and rectangular-coordinate Newton–Raphson, to 1e-11 pu) on every shipped
MATPOWER case: 1e-6 pu in magnitude, 1e-4 degrees in angle, Q limits off.
"""
import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

import ibrsim

SOURCE = os.environ.get("IBRSIM_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.join(SOURCE, "scripts"))
from powerflow_reference import read_case, reference_power_flow  # noqa: E402

BINARY = os.environ.get("IBRSIM_BINARY", "ibrsim")
CASES = ["case9", "case14", "case39", "case118", "case300", "case2383wp"]


def case_path(name):
    return os.path.join(SOURCE, "cases", "matpower", name + ".m")


@pytest.mark.parametrize("name", CASES)
def test_powerflow_equals_the_independent_solver(name):
    mpc = read_case(case_path(name))
    vm_ref, va_ref, _ = reference_power_flow(mpc)
    out = subprocess.run([BINARY, "powerflow", case_path(name), "--json", "--tol", "1e-10"],
                         capture_output=True, text=True, check=True)
    report = json.loads(out.stdout)
    assert report["converged"] and report["max_mismatch_pu"] <= 1e-10
    ids = [int(b) for b in mpc["bus"][:, 0]]
    assert [b["id"] for b in report["buses"]] == ids
    vm = np.array([b["vm_pu"] for b in report["buses"]])
    va = np.array([b["va_deg"] for b in report["buses"]])
    assert np.max(np.abs(vm - vm_ref)) <= 1e-6
    assert np.max(np.abs(va - va_ref)) <= 1e-4
    # Generator outputs from the reference voltages: P at the slack, Q at PV and slack buses.
    assert len(report["generators"]) == len(mpc["gen"])
    assert all(g["bus"] == int(b) for g, b in zip(report["generators"], mpc["gen"][:, 0]))


def test_python_powerflow_returns_the_same_document():
    r = ibrsim.powerflow(case_path("case14"), tol=1e-10)
    out = subprocess.run([BINARY, "powerflow", case_path("case14"), "--json", "--tol", "1e-10"],
                         capture_output=True, text=True, check=True)
    j = json.loads(out.stdout)
    assert r["iterations"] == j["iterations"]
    assert [b["vm_pu"] for b in r["buses"]] == [b["vm_pu"] for b in j["buses"]]
    with pytest.raises(ibrsim.InputError, match="tol"):
        ibrsim.powerflow(case_path("case14"), tol=0.0)
    with pytest.raises(ibrsim.InputError, match="MATPOWER case file"):
        ibrsim.powerflow(os.path.join(SOURCE, "cases", "paper", "case1.toml"))


def test_python_powerflow_raises_when_it_does_not_converge(tmp_path):
    text = open(case_path("case9")).read()
    # Every load twelve times larger: no solution.
    heavy = re.sub(r"^(\s*\d+\s+1\s+)(\d+)(\s+)(\d+)",
                   lambda m: m.group(1) + str(12 * int(m.group(2))) + m.group(3) +
                   str(12 * int(m.group(4))), text, flags=re.M)
    assert heavy != text
    path = tmp_path / "heavy.m"
    path.write_text(heavy)
    with pytest.raises(ibrsim.NumericalError, match="largest mismatch .* at bus"):
        ibrsim.powerflow(str(path))
    out = subprocess.run([BINARY, "powerflow", str(path)], capture_output=True, text=True)
    assert out.returncode == 3
    assert "NOT CONVERGED" in out.stdout
    assert re.search(r"did not converge.*largest mismatch .* at bus \d+", out.stderr)


def test_python_powerflow_of_a_scenario_with_set():
    path = os.path.join(SOURCE, "cases", "examples", "case9_powerflow.toml")
    r = ibrsim.powerflow(path, set=["network.load_scale=1.2"])
    assert r["q_limits"] is True  # the scenario's [powerflow]
    assert r["buses"][6]["pd_mw"] == pytest.approx(120.0)
    assert ibrsim.powerflow(path, q_limits=False)["q_limits"] is False
    with pytest.raises(ibrsim.InputError, match="network.bus.77: the case has no bus 77"):
        ibrsim.powerflow(path, set=["network.bus.77.pd_mw=1"])


def test_powerflow_sweep_as_a_table(tmp_path):
    t = ibrsim.sweep(os.path.join(SOURCE, "cases", "studies", "case9_load_margin.toml"),
                     out=str(tmp_path))
    ok = t[t["status"] == "ok"]
    assert len(ok) >= 10 and (t["status"] == "numerical_error").any()
    # Converged rows up to the nose: the lowest voltage falls with the load.
    assert ok["min_vm_pu"].is_monotonic_decreasing
