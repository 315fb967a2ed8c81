"""The Python package returns what the command line prints, and raises what it refuses."""
import json
import math
import os

import numpy as np
import pytest

import ibrsim
from conftest import BINARY, case, cli_json


def close(a, b, rel=1e-9):
    """Recursive equality of JSON-like data, numbers to a relative tolerance."""
    if isinstance(a, dict):
        assert set(a) == set(b), (set(a) ^ set(b))
        for k in a:
            close(a[k], b[k], rel)
    elif isinstance(a, list):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            close(x, y, rel)
    elif isinstance(a, float) or isinstance(b, float):
        assert math.isclose(a, b, rel_tol=rel, abs_tol=1e-12), (a, b)
    else:
        assert a == b


def test_analyze_equals_the_cli_json():
    s = ibrsim.load(case("case1"))
    close(s.analyze(delta_deg=[0.0, -30.0]), cli_json("analyze", case("case1"), "--delta-deg", "0",
                                                     "--delta-deg", "-30"))


def test_set_equals_the_cli_set():
    s = ibrsim.load(case("case2")).set("converter.gfl.pll.kp", 20).set("converter.gfl.lvrt.strategy", "decoupled")
    close(s.analyze(), cli_json("analyze", case("case2"), "--set", "converter.gfl.pll.kp=20", "--set",
                                "converter.gfl.lvrt.strategy=decoupled"))


def test_simulate_equals_the_cli_summary_and_series(tmp_out):
    s = ibrsim.load(case("case1"))
    r = s.simulate()
    cli_json_dir = os.path.join(tmp_out, "c1")
    import subprocess
    p = subprocess.run([BINARY, "simulate", case("case1"), "--out", cli_json_dir], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    with open(os.path.join(cli_json_dir, "summary.json")) as f:
        summary = json.load(f)
    assert "wall_time_s" not in summary  # reproducible: the wall time is r.wall_time_s
    assert r.wall_time_s > 0
    got = dict(r.summary)
    close(got, summary)
    path = os.path.join(cli_json_dir, "timeseries.csv")
    with open(path) as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert list(r.columns) == header  # "gfl.u_pu": numpy's genfromtxt(names=True) drops the dot
    for k, name in enumerate(header):
        np.testing.assert_allclose(r[name], data[:, k], rtol=1e-8, atol=1e-9)
    assert isinstance(r["u_pu"], np.ndarray) and r["u_pu"].shape == (1001,)
    assert any("fault f1 applied" in e for e in r.events)


def test_cct_and_domain_equal_the_cli():
    s = ibrsim.load(case("fig12"))
    close(s.cct(tol_s=1e-3), cli_json("cct", case("fig12"), "--tol-s", "1e-3"))
    four = s.cct(tol_s=1e-3, probes=4)
    assert four["probes_per_round"] == 4
    close(four, cli_json("cct", case("fig12"), "--tol-s", "1e-3", "--probes", "4"))
    c2 = ibrsim.load(case("case2")).set("converter.gfl.pll.kp", 20)
    close(c2.cct(tol_s=1e-3, max_s=0.5, engine="emt"),
          cli_json("cct", case("case2"), "--set", "converter.gfl.pll.kp=20", "--tol-s", "1e-3", "--max-s", "0.5",
                   "--engine", "emt"))
    d = s.domain(method="both", grid_points=41)
    cli = cli_json("domain", case("fig12"), "--method", "both", "--grid-points", "41", "--out",
                   os.path.join(os.environ.get("TMPDIR", "/tmp"), "ibrsim-pytest-domain"))
    cli.pop("out")
    boundary, grid = d.pop("boundary"), d.pop("grid")
    close(d, cli)
    assert grid["stable"].shape == (41 * 41,)
    assert boundary["delta_deg"].shape[0] == cli["boundary_points"]
    # On the 9-bus system the machines are fixed sources E' behind x'_d, as on the command line.
    d5 = ibrsim.load(case("case5")).domain()
    cli5 = cli_json("domain", case("case5"), "--out",
                    os.path.join(os.environ.get("TMPDIR", "/tmp"), "ibrsim-pytest-domain5"))
    cli5.pop("out")
    d5.pop("boundary")
    close(d5, cli5)
    assert any("E'" in n for n in d5["notes"])


def test_emt_engine_from_python():
    r = ibrsim.load(case("case1")).simulate(engine="emt")
    assert r.engine == "emt" and r.summary["engine"] == "emt"
    assert r["u_pu"].shape == (1001,)
    assert r.waveforms == {}
    w = ibrsim.load(case("case1")).set("fault.f1.start_s", 0.04).set("simulation.t_end_s", 0.05) \
        .simulate(engine="emt", waveforms=True).waveforms
    assert sorted(w) == ["i_a_pu", "i_b_pu", "i_c_pu", "t_s", "v_a_pu", "v_b_pu", "v_c_pu"]
    assert w["t_s"].shape == w["v_a_pu"].shape and w["t_s"].shape[0] > 2000  # every 20 µs step
    # A balanced set before the (three-phase) fault: the phases sum to zero.
    pre = w["t_s"] < 0.04
    assert abs(w["v_a_pu"][pre] + w["v_b_pu"][pre] + w["v_c_pu"][pre]).max() < 1e-6
    with pytest.raises(ibrsim.InputError, match="waveforms need engine='emt'"):
        ibrsim.load(case("case1")).simulate(waveforms=True)


def test_surface_and_phase_diagram_arrays():
    a = ibrsim.load(case("fig3")).analyze(surface=True)
    assert a["surface"]["u_pu"].shape == (121 * 73,)
    p = ibrsim.load(case("fig6")).analyze(phase_diagram=True, phase_delta_deg=130.0)
    assert p["phase_diagram"]["post_fault"]["delta_deg"] == pytest.approx(130.0)


def test_input_errors_are_exceptions_with_the_cli_message():
    with pytest.raises(ibrsim.InputError, match="cannot open the scenario file"):
        ibrsim.load("/nonexistent/case.toml")
    s = ibrsim.load(case("case1"))
    with pytest.raises(ibrsim.InputError, match=r"converter\.gfl\.pll\.ki: expected a number"):
        s.set("converter.gfl.pll.ki", "abc")
    assert s.overrides == []  # a refused value leaves the scenario as it was
    with pytest.raises(ibrsim.InputError, match=r'unknown value "fast"'):
        s.set("converter.gfl.lvrt.strategy", "fast")
    with pytest.raises(ibrsim.InputError, match="did you mean 'kp'"):
        s.set("converter.gfl.pll.kpp", 3)
    with pytest.raises(ibrsim.InputError):
        s.set("converter.gfl.pll.ki", object())
    with pytest.raises(ibrsim.InputError, match="not available"):
        s.simulate(engine="pscad")
    with pytest.raises(ValueError):  # InputError is a ValueError
        s.domain(method="fast")


def test_study_options_are_checked_as_on_the_command_line():
    # The library checks them, for the CLI and for Python alike, naming the Python keyword.
    s = ibrsim.load(case("fig12"))
    with pytest.raises(ibrsim.InputError, match="grid_points: expected 3 to 5001"):
        s.domain(method="grid", grid_points=0)
    with pytest.raises(ibrsim.InputError, match="omega_max: expected an omega window"):
        s.domain(omega_max=-1)
    with pytest.raises(ibrsim.InputError, match="delta_half_width_deg: "):
        s.domain(delta_half_width_deg=float("nan"))
    with pytest.raises(ibrsim.InputError, match="delta_deg: expected a PLL angle"):
        ibrsim.load(case("case1")).analyze(delta_deg=[float("nan")])
    with pytest.raises(ibrsim.InputError, match="tol_s: "):
        ibrsim.load(case("case1")).cct(tol_s=float("inf"))


def test_a_path_with_a_nul_is_refused():
    with pytest.raises(ibrsim.InputError, match="NUL"):
        ibrsim.load(case("case1") + "\0.toml")


def test_a_string_with_a_line_break_stays_one_value():
    # Python strings are written as TOML strings: the line break is inside the value, and the
    # value is refused for what it is, not half applied.
    s = ibrsim.load(case("case1"))
    with pytest.raises(ibrsim.InputError, match="unknown value"):
        s.set("converter.gfl.lvrt.strategy", "decoupled\nconverter.gfl.pll.kp = 1e5")
    assert s.overrides == []


def test_numerical_failure_is_an_exception():
    s = ibrsim.load(case("case1"))
    for k in ("measurement_tau_s", "current_tau_s", "delay_s"):
        s.set("converter.gfl.dynamics." + k, 0.0)
    s.set("converter.gfl.lvrt.strategy", "decoupled")
    with pytest.raises(ibrsim.NumericalError, match="eq. 11"):
        s.simulate()


def test_every_public_function_has_a_docstring():
    for obj in (ibrsim.load, ibrsim.Scenario.set, ibrsim.Scenario.simulate, ibrsim.Scenario.analyze,
                ibrsim.Scenario.cct, ibrsim.Scenario.domain, ibrsim.SimulationResult):
        assert obj.__doc__ and len(obj.__doc__.strip()) > 20, obj
