#!/usr/bin/env python3
"""`make run`'s main job: the paper's Case 1 with both LVRT strategies, results written to
out/case1-traditional and out/case1-decoupled, and a comparison table with the paper.

Usage: run_case1.py IBRSIM [OUT_DIR]
Standard library only.
"""
import json
import os
import subprocess
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
PAPER = {  # SPEC.md §8, Case 1 (PSCAD/EMTDC)
    "max_voltage_pu_post": (1.246, 1.182),
    "max_q_mvar_post": (82.24, 46.34),
    "q_zero_time_s": (0.075, 0.043),
}
ROWS = [
    ("delta_change_on_fault_deg", "delta_c change during the fault", "deg", "{:.1f}"),
    ("max_voltage_pu_post", "max U_c after clearing", "pu", "{:.3f}"),
    ("max_q_mvar_post", "max Q_c after clearing", "MVAr", "{:.2f}"),
    ("q_zero_time_s", "Q_c back to zero after clearing", "s", "{:.3f}"),
    ("min_p_mw_post", "min P_c after clearing", "MW", "{:.1f}"),
    ("recovery_time_s", "U_c back in [0.9, 1.1] after", "s", "{:.3f}"),
    ("synchronism", "synchronism", "", "{}"),
]


def main(argv):
    ibrsim = argv[1]
    out = argv[2] if len(argv) > 2 else "out"
    case = os.path.join(ROOT, "cases", "paper", "case1.toml")
    res = {}
    for st in ("traditional", "decoupled"):
        d = os.path.join(out, "case1-" + st)
        p = subprocess.run([ibrsim, "simulate", case, "--out", d, "--set",
                            "converter.gfl.lvrt.strategy=" + st], capture_output=True, text=True)
        if p.returncode != 0:
            sys.stderr.write(p.stderr)
            return p.returncode
        with open(os.path.join(d, "summary.json")) as f:
            res[st] = json.load(f)
    f = lambda v, spec: "-" if v is None else spec.format(v)
    print("Paper Case 1 (impedance load, nearby fault, 0.15 s), RMS engine vs the paper (PSCAD/EMTDC)")
    print()
    hdr = ("quantity", "unit", "trad. paper", "trad. ibrsim", "dec. paper", "dec. ibrsim")
    table = []
    for key, label, unit, spec in ROWS:
        pt, pd = PAPER.get(key, (None, None))
        table.append((label, unit, f(pt, spec), f(res["traditional"][key], spec), f(pd, spec),
                      f(res["decoupled"][key], spec)))
    widths = [max(len(r[i]) for r in table + [hdr]) for i in range(len(hdr))]
    line = lambda r: "  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip()
    print(line(hdr))
    print("  ".join("-" * w for w in widths))
    for r in table:
        print(line(r))
    print()
    print("Results: %s/case1-traditional, %s/case1-decoupled (timeseries.csv, summary.json)" % (out, out))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
