#!/usr/bin/env python3
"""Calibrates the converter's unknown inner dynamics once, against the paper's Case 1 numbers.

The paper (PSCAD/EMTDC) does not give its measurement filter, current-loop response or delays;
SPEC.md asks to calibrate them once and use the same values in every case. This script runs
`ibrsim simulate` on cases/paper/case1.toml over a grid of (measurement_tau_s, current_tau_s,
delay_s), with both LVRT strategies, and ranks the points by the mean absolute relative error
over the six Case 1 numbers of SPEC.md §8. The calibration in the case files was made with
the RMS engine (the default here); `--engine emt` ranks the same grid by the EMT engine, and
`--engine both` by the mean of the two. `--point TM,TI,TD` (seconds) prints one point's errors
and its rank. Standard library only.

Usage: calibrate_dynamics.py IBRSIM [--engine rms|emt|both] [--top N] [--jobs N] [--point TM,TI,TD]
"""
import itertools
import json
import os
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor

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


def run(ibrsim, case, engine, strategy, dyn, out):
    cmd = [ibrsim, "simulate", case, "--engine", engine, "--out", out, "--set",
           "converter.gfl.lvrt.strategy=" + strategy]
    for k, v in dyn.items():
        cmd += ["--set", "converter.gfl.dynamics.%s=%g" % (k, v)]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        return None
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)


def option(argv, name, default):
    return argv[argv.index(name) + 1] if name in argv else default


def main(argv):
    ibrsim = argv[1]
    top = int(option(argv, "--top", "10"))
    jobs = int(option(argv, "--jobs", str(os.cpu_count() or 1)))
    which = option(argv, "--engine", "rms")
    if which not in ("rms", "emt", "both"):
        print("--engine: expected rms, emt or both", file=sys.stderr)
        return 2
    engines = ("rms", "emt") if which == "both" else (which,)
    point = option(argv, "--point", None)
    case = os.path.join(os.path.dirname(__file__), "..", "cases", "paper", "case1.toml")
    points = [dict(zip(GRID.keys(), values)) for values in itertools.product(*GRID.values())]
    if point is not None:
        extra = dict(zip(GRID.keys(), (float(x) for x in point.split(","))))
        if extra not in points:
            points.append(extra)
    with tempfile.TemporaryDirectory() as tmp:
        tasks = [(i, engine, strategy) for i in range(len(points)) for engine in engines
                 for strategy in ("traditional", "decoupled")]

        def work(task):
            i, engine, strategy = task
            out = os.path.join(tmp, "%d-%s-%s" % task)
            return task, run(ibrsim, case, engine, strategy, points[i], out)

        with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
            summaries = dict(pool.map(work, tasks))
    results = []
    for i, dyn in enumerate(points):
        errs, got = [], {}
        for engine in engines:
            for (st, key), target in TARGETS.items():
                s = summaries[(i, engine, st)]
                v = None if s is None else s.get(key)
                got[(engine, st, key)] = v
                errs.append(1.0 if v is None else abs(v - target) / abs(target))
        results.append((sum(errs) / len(errs), dyn, got))
    results.sort(key=lambda r: r[0])

    def show(rank, err, dyn, got):
        print("#%d  mean rel. error %.3f  %s" % (rank, err, " ".join("%s=%g" % kv for kv in dyn.items())))
        for engine in engines:
            for (st, key), target in TARGETS.items():
                v = got[(engine, st, key)]
                print("    %-4s %-11s %-20s %8s  (paper %g)" % (engine, st, key, "-" if v is None else "%.4g" % v, target))

    for rank, (err, dyn, got) in enumerate(results[:top], 1):
        show(rank, err, dyn, got)
    if point is not None:
        for rank, (err, dyn, got) in enumerate(results, 1):
            if dyn == extra:
                print("the point asked for:")
                show(rank, err, dyn, got)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
