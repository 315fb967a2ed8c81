"""Issue #27: Scenario.smallsignal() returns the JSON of `ibrsim smallsignal --json` as a dict;
bad input raises ibrsim.InputError naming the Python keyword."""
import pytest

import ibrsim
from conftest import case, cli_json


def test_smallsignal_equals_the_cli_json():
    s = ibrsim.load(case("case1"))
    d = s.smallsignal()
    doc = cli_json("smallsignal", case("case1"), "--json")
    assert d["equilibrium"] is True
    assert d["operating_point"]["at"] == "pre_fault"
    assert [x["name"] for x in d["states"]] == [x["name"] for x in doc["states"]]
    assert len(d["eigenvalues"]) == len(doc["eigenvalues"]) == 10
    for a, b in zip(d["eigenvalues"], doc["eigenvalues"]):
        for k in ("re", "im", "frequency_hz", "damping_ratio"):
            assert a[k] == pytest.approx(b[k], rel=1e-12, abs=1e-12)
    assert len(d["participation"]) == 10 and len(d["participation"][0]) == 10
    # The PLL's pair is the least damped: -K_p·u_gd/2 ± j·... with ζ ≈ 0.31 in Case 1.
    least = d["least_damped"][0]
    assert least["frequency_hz"] == pytest.approx(4.714, rel=1e-3)
    assert {x["state"] for x in least["dominant_states"]} == {"gfl.delta", "gfl.pll_integrator"}


def test_smallsignal_operating_points():
    s = ibrsim.load(case("case1"))
    on = s.smallsignal(at="on_fault")
    assert on["equilibrium"] is False and on["eigenvalues"] == []
    assert "gfl.pll_integrator" in on["equilibrium_note"]
    frozen = s.smallsignal(at="t=0.2", modes=2)
    assert frozen["equilibrium"] is False
    assert len(frozen["least_damped"]) == 2
    assert frozen["operating_point"]["devices"][0]["modes"]["lvrt_active"] is True


def test_smallsignal_bad_input_names_the_keyword():
    s = ibrsim.load(case("case1"))
    with pytest.raises(ibrsim.InputError, match="at: expected pre_fault"):
        s.smallsignal(at="bogus")
    with pytest.raises(ibrsim.InputError, match="outside the run"):
        s.smallsignal(at="t=9")
    with pytest.raises(ibrsim.InputError, match="fault: no fault"):
        s.smallsignal(at="on_fault", fault="nope")


def test_smallsignal_sigma_gives_the_modes_nearest_the_shift():
    s = ibrsim.load(case("case1"))
    d = s.smallsignal(modes=1, sigma="-9+29j")
    assert d["method"]["eigenvalues"] == "shift_invert"
    assert len(d["eigenvalues"]) == 2
    dense = s.smallsignal()["least_damped"][0]
    assert d["least_damped"][0]["im"] == pytest.approx(dense["im"], rel=1e-8)
    with pytest.raises(ibrsim.InputError, match="sigma"):
        s.smallsignal(sigma="1+2")


def test_figure_helpers_scr_and_pll_bandwidth():
    """The SCR of the map's Z_c values (cases/studies/case1_smallsignal_pll_scr.toml) and the
    PLL's -3 dB bandwidth, against a direct evaluation."""
    import cmath
    import math

    from ibrsim import figures

    assert figures._case1_scr(complex(0.531572, 0.531572)) == pytest.approx(1.0, rel=1e-5)
    assert figures._case1_scr(complex(0.1, 0.1)) == pytest.approx(3.66, rel=1e-3)  # Case 1
    for kp, ki in ((5.0, 1000.0), (80.0, 1000.0), (20.0, 500.0)):
        f = figures._pll_bandwidth_hz(kp, ki)
        s = 2j * math.pi * f
        h = (kp * s + ki) / (s * s + kp * s + ki)
        assert abs(h) == pytest.approx(1.0 / math.sqrt(2.0), rel=1e-9)
        assert cmath.isfinite(h)
