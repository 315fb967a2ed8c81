#!/usr/bin/env python3
"""Calibrates the induction motor's inertia once, against the paper's Case 3 (SPEC.md §8).

The paper gives the motor's circuit (Table III) but not its rating, inertia or loading. The
rating and loading set the static picture (Fig. 8's critical angle) and are kept; the inertia
decides how long a fault the motor rides through. The paper's Case 3 is a PSCAD simulation, whose
induction machine is a flux model, so the target is our EMT engine (fifth-order motor): the
inertia H at which the longest fault meeting GB/T 19963.1 under the traditional law is the
paper's 0.180 s. The decoupled law's longest fault (paper: 0.224 s) is then a prediction, not a
target. The result goes into cases/paper/case3.toml and fig8.toml by hand (docs/MODEL.md §9).
Standard library only.

Usage: calibrate_motor.py IBRSIM [--lo 1.0] [--hi 2.0]
"""
import json
import os
import subprocess
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
CASE = os.path.join(ROOT, "cases", "paper", "case3.toml")
TARGET_S = 0.180  # SPEC.md §8: Case 3, traditional


def longest_fault(ibrsim, h, strategy="traditional", engine="emt"):
    cmd = [ibrsim, "cct", CASE, "--engine", engine, "--criterion", "lvrt-curve:gbt19963", "--tol-s", "1e-4",
           "--set", "motor.im.h_s=%.6g" % h, "--set", "converter.gfl.lvrt.strategy=" + strategy]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(p.stderr.strip())
    return json.loads(p.stdout)["cct_s"]


def main(argv):
    ibrsim = argv[1]
    lo = float(argv[argv.index("--lo") + 1]) if "--lo" in argv else 1.0
    hi = float(argv[argv.index("--hi") + 1]) if "--hi" in argv else 2.0
    f_lo, f_hi = longest_fault(ibrsim, lo), longest_fault(ibrsim, hi)
    if not (f_lo < TARGET_S < f_hi):
        print("the target %.3f s is not bracketed: %.4f s at H = %g, %.4f s at H = %g" % (TARGET_S, f_lo, lo, f_hi, hi))
        return 1
    while hi - lo > 0.005:  # the longest fault grows about 0.1 s per second of H
        mid = 0.5 * (lo + hi)
        f = longest_fault(ibrsim, mid)
        print("H = %.4f s: longest traditional fault %.4f s" % (mid, f))
        if f < TARGET_S:
            lo = mid
        else:
            hi = mid
    h = round(0.5 * (lo + hi), 2)
    print("H = %.2f s" % h)
    for engine in ("emt", "rms"):
        t, d = longest_fault(ibrsim, h, "traditional", engine), longest_fault(ibrsim, h, "decoupled", engine)
        print("  %s: traditional %.4f s, decoupled %.4f s (%+.1f %%; the paper: 0.180 / 0.224 s, +24.4 %%)"
              % (engine, t, d, 100 * (d / t - 1)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
