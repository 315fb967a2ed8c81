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
