"""ibrsim: transient voltage stability of grid-following inverter-based resources.

A PLL-synchronised converter with traditional or decoupled LVRT control in general networks:
the Section II-III analysis, RMS time-domain simulation, stability domains and critical clearing
times of Sun et al., "A Novel Decoupled LVRT Control Strategy ...".

    import ibrsim
    s = ibrsim.load("cases/paper/case1.toml")
    s.set("converter.gfl.lvrt.strategy", "decoupled")
    r = s.simulate()                  # r["u_pu"], r.columns, r.summary
    s.analyze(delta_deg=[130.0])      # the same keys as `ibrsim analyze`
    s.cct(criterion="synchronism")    # as `ibrsim cct`
    s.domain(method="both")           # as `ibrsim domain`

Errors arrive as ibrsim.InputError (bad input, a ValueError) and ibrsim.NumericalError
(a solver that cannot proceed, a RuntimeError), with the command line's messages.
"""
from ._ibrsim import InputError, NumericalError, Scenario, SimulationResult, load

__all__ = ["InputError", "NumericalError", "Scenario", "SimulationResult", "load"]
__version__ = "0.1.0"
