"""The RMS engine against SciPy on the ideal converter of eq. (13): cases/paper/fig12.toml (all
converter dynamics zero, the paper's ideal model) integrated by solve_ivp (LSODA, rtol 1e-10,
atol 1e-12) from SPEC.md alone (peers.IdealConverter), against `ibrsim simulate` (RMS) and
`ibrsim cct` run at the tolerances stated here: rtol 1e-8, atol 1e-10, max_step_s 1 ms.

Tolerances (the issue's): δ_c within 0.01° at every output instant (1 ms), for a fault well
inside the stability domain and one that ends in a pole slip (0.31 s, past the CCT); the CCT
within 1e-5 s, both bisections narrowed to 1e-6 s. Traditional LVRT (the law the reference
implements)."""
import json

import numpy as np
import pytest

import peers

TIGHT = ["simulation.rtol=1e-8", "simulation.atol=1e-10", "simulation.max_step_s=0.001"]
DELTA_TOL_DEG = 0.01
CCT_TOL_S = 1e-5


def sets(overrides):
    return [a for o in overrides for a in ("--set", o)]


@pytest.mark.parametrize("duration_s", [0.1, 0.31])
def test_fig12_trajectory(duration_s, tmp_path):
    scenario = peers.case("fig12")
    ref = peers.IdealConverter(scenario)
    t, delta, _ = ref.simulate(1.0, duration=duration_s)
    peers.ibrsim("simulate", scenario, *sets(TIGHT + [f"fault.f1.duration_s={duration_s}"]),
                 "--out", str(tmp_path))
    rms = peers.read_csv(str(tmp_path / "timeseries.csv"))
    # The runs stop at 1 s; both series are on the same 1 ms grid.
    diff = np.interp(rms["t_s"], t, np.degrees(delta)) - rms["delta_deg"]
    assert np.max(np.abs(diff)) < DELTA_TOL_DEG, (np.max(np.abs(diff)),
                                                   rms["t_s"][np.argmax(np.abs(diff))])
    # Not a trivial agreement: the fault moves δ_c by tens of degrees.
    assert np.ptp(rms["delta_deg"]) > 20.0


def test_fig12_cct():
    scenario = peers.case("fig12")
    out, _ = peers.ibrsim("cct", scenario, *sets(TIGHT), "--tol-s", "1e-6")
    cct = json.loads(out)
    lo, hi, _ = peers.IdealConverter(scenario).cct(0.2, 0.4, 1e-6)
    assert cct["cct_s"] is not None
    assert abs(cct["cct_s"] - lo) < CCT_TOL_S, (cct, lo, hi)
