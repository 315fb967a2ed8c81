#!/usr/bin/env python3
"""Calibrates the converter's unknown inner dynamics once, against the paper's Case 1 numbers.

The paper (PSCAD/EMTDC) does not give its measurement filter, current-loop response or delays;
SPEC.md asks to calibrate them once and use the same values in every case. This script runs
`ibrsim simulate` on cases/paper/case1.toml over a grid of (measurement_tau_s, current_tau_s,
delay_s), with both LVRT strategies, and ranks the points by the mean absolute relative error
over the six Case 1 numbers of SPEC.md §8. Standard library only.

Usage: calibrate_dynamics.py IBRSIM [--top N]
"""
import itertools
import json
import os
import subprocess
import sys
import tempfile

TARGETS = {  # SPEC.md §8, Case 1
    ("traditional", "max_voltage_pu_post"): 1.246,
    ("traditional", "max_q_mvar_post"): 82.24,
    ("traditional", "q_zero_time_s"): 0.075,
    ("decoupled", "max_voltage_pu_post"): 1.182,
    ("decoupled", "max_q_mvar_post"): 46.34,
    ("decoupled", "q_zero_time_s"): 0.043,
}
GRID = {
    "measurement_tau_s": [0.002, 0.003, 0.004, 0.005, 0.006, 0.008, 0.01, 0.016, 0.02],
    "current_tau_s": [0.002, 0.003, 0.005, 0.007, 0.01, 0.02],
    "delay_s": [0.0, 0.0005, 0.001, 0.0015, 0.002, 0.003],
}


def run(ibrsim, case, strategy, dyn, out):
    cmd = [ibrsim, "simulate", case, "--out", out, "--set",
           "converter.gfl.lvrt.strategy=" + strategy]
    for k, v in dyn.items():
        cmd += ["--set", "converter.gfl.dynamics.%s=%g" % (k, v)]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        return None
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)


def main(argv):
    ibrsim = argv[1]
    top = int(argv[argv.index("--top") + 1]) if "--top" in argv else 10
    case = os.path.join(os.path.dirname(__file__), "..", "cases", "paper", "case1.toml")
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for values in itertools.product(*GRID.values()):
            dyn = dict(zip(GRID.keys(), values))
            errs, got = [], {}
            for strategy in ("traditional", "decoupled"):
                s = run(ibrsim, case, strategy, dyn, os.path.join(tmp, strategy))
                for (st, key), target in TARGETS.items():
                    if st != strategy:
                        continue
                    v = None if s is None else s.get(key)
                    got[(st, key)] = v
                    errs.append(1.0 if v is None else abs(v - target) / abs(target))
            results.append((sum(errs) / len(errs), dyn, got))
    results.sort(key=lambda r: r[0])
    for err, dyn, got in results[:top]:
        print("mean rel. error %.3f  %s" % (err, " ".join("%s=%g" % kv for kv in dyn.items())))
        for (st, key), target in TARGETS.items():
            v = got[(st, key)]
            print("    %-11s %-20s %8s  (paper %g)" % (st, key, "-" if v is None else "%.4g" % v, target))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
