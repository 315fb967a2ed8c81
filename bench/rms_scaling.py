#!/usr/bin/env python3
"""The RMS engine's cost per step against the network's size (issue #25): case9 to
case13659pegase, every generator a classical machine with the typical data of the examples
(cases/examples/case2383wp_dynamic.toml), the Q limits enforced in the power flow, a three-phase
fault of 0.05 s at a load bus, in the buses' (sparse) formulation.

The cost of a step is the engine's time after its set-up (reading the case, the power flow, the
steady state: `simulate` reports both, to the µs) over the steps, 3 s simulated; the minimum of
REPS runs (3 by default; three times as many for the five small cases). Each run is a whole `ibrsim simulate`
process, repeated and the minimum kept (the machine is shared). Writes a log-log plot with the
fitted slope and prints a Markdown table (docs/PERFORMANCE.md).

  make bench-scaling            (or: bench/rms_scaling.py BUILD/bin/ibrsim OUT.png)
"""
import math
import os
import re
import subprocess
import sys
import tempfile

import numpy as np

# (case, base kV, f Hz, fault bus): a load bus of each case.
CASES = [
    ("case9", 345, 60, "5"),
    ("case14", 135, 60, "4"),
    ("case39", 345, 60, "16"),
    ("case118", 138, 60, "49"),
    ("case300", 230, 60, "9"),
    ("case_ACTIVSg2000", 115, 60, "1064"),
    ("case2383wp", 400, 50, "183"),
    ("case_ACTIVSg10k", 345, 60, "10198"),
    ("case13659pegase", 380, 50, "3"),
]

SCENARIO = """title = "{case}: classical machines, fault at bus {bus}"
[system]
s_base_mva = 100
u_base_kv = {kv}
f_hz = {f}
[network]
matpower = "{root}/cases/matpower/{case}.m"
[network.default_machine]
model = "classical"
h_s = 5.0
xd1_pu = 0.3
d_pu = 2.0
[powerflow]
q_limits = true
[fault.f1]
bus = "{bus}"
z_pu = [0.0, 0.01]
start_s = 0.1
duration_s = 0.05
[simulation]
t_end_s = {t_end}
output_step_s = 0.01
rms_network = "buses"
"""


def run(binary, scenario, out):
    """(engine seconds, set-up seconds, steps) of one whole process: what `simulate` reports."""
    p = subprocess.run([binary, "simulate", scenario, "--out", out], capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"{scenario}: exit {p.returncode}: {p.stderr.strip()[:400]}")
    m = re.search(r"(\d+) steps, ([0-9.]+) s wall \(([0-9.]+) s set-up\)", p.stdout)
    return float(m.group(2)), float(m.group(3)), int(m.group(1))


def peak_rss_mb(binary, scenario, out):
    """The process's own peak resident set, by GNU time (Debian's `time`) where it is installed:
    a child's ru_maxrss as Python sees it includes this interpreter's ~30 MB from before the
    child's exec, which is the fallback (an upper bound) without it."""
    if os.path.exists("/usr/bin/time"):
        p = subprocess.run(["/usr/bin/time", "-f", "%M", binary, "simulate", scenario, "--out",
                            out], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        return float(p.stderr.strip().splitlines()[-1]) / 1024.0
    proc = subprocess.Popen([binary, "simulate", scenario, "--out", out],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, _, usage = os.wait4(proc.pid, 0)
    return usage.ru_maxrss / 1024.0


def main():
    binary = sys.argv[1] if len(sys.argv) > 1 else "build/bin/ibrsim"
    png = sys.argv[2] if len(sys.argv) > 2 else "docs/figures/rms_scaling.png"
    reps = int(os.environ.get("REPS", "3"))
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for case, kv, f, bus in CASES:
            t_end = 3.0
            path = os.path.join(tmp, f"{case}.toml")
            with open(path, "w") as fh:
                fh.write(SCENARIO.format(case=case, kv=kv, f=f, bus=bus, root=root, t_end=t_end))
            runs = [run(binary, path, os.path.join(tmp, "out"))
                    for _ in range(reps if len(rows) >= 5 else 3 * reps)]
            w_long, setup, s_long = min(runs, key=lambda r: r[0] - r[1])
            per_step = (w_long - setup) / s_long
            rss = peak_rss_mb(binary, path, os.path.join(tmp, "out"))
            rows.append((case, per_step, setup, w_long, s_long, rss, t_end))
            print(f"{case}: {per_step * 1e3:.4f} ms/step, set-up {setup:.3f} s, {t_end:g} s in "
                  f"{w_long:.3f} s ({s_long} steps), {rss:.1f} MB", file=sys.stderr)
    sizes = {"case9": 9, "case14": 14, "case39": 39, "case118": 118, "case300": 300,
             "case_ACTIVSg2000": 2000, "case2383wp": 2383, "case_ACTIVSg10k": 10000,
             "case13659pegase": 13659}
    n = np.array([sizes[r[0]] for r in rows], float)
    c = np.array([r[1] for r in rows])
    slope, intercept = np.polyfit(np.log(n), np.log(c), 1)
    # The slope over the large cases alone (≥ 300 buses), where fixed costs per step are small.
    big = n >= 300
    slope_big = np.polyfit(np.log(n[big]), np.log(c[big]), 1)[0]
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.loglog(n, c * 1e3, "o", label="measured")
    xs = np.logspace(math.log10(n.min()), math.log10(n.max()), 50)
    ax.loglog(xs, np.exp(intercept) * xs ** slope * 1e3, "-",
              label=f"fit: slope {slope:.2f} (≥ 300 buses: {slope_big:.2f})")
    for (case, *_), x, y in zip(rows, n, c):
        ax.annotate(case.replace("case_", "").replace("case", ""), (x, y * 1e3),
                    textcoords="offset points", xytext=(4, -10), fontsize=7)
    ax.set_xlabel("buses")
    ax.set_ylabel("engine time per RMS step (ms)")
    ax.set_title("RMS engine, buses' formulation (sparse, KLU)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    os.makedirs(os.path.dirname(png) or ".", exist_ok=True)
    fig.savefig(png, dpi=120)
    print("| case | buses | ms per step | set-up (s) | simulated (s) | engine (s) | steps | peak RSS (MB) |")
    print("|---|---|---|---|---|---|---|---|")
    for (case, per_step, setup, w, s, rss, t_end), x in zip(rows, n):
        print(f"| {case} | {int(x)} | {per_step * 1e3:.4f} | {setup:.3f} | {t_end:g} | {w:.3f} | {s} "
              f"| {rss:.1f} |")
    print(f"\nfitted slope (log-log, all cases): {slope:.3f}; ≥ 300 buses: {slope_big:.3f}")


if __name__ == "__main__":
    main()
