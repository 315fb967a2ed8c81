#!/usr/bin/env python3
"""`make bench-peers`: ibrsim beside its independent peers (tests/peers/peers.py) on the same
circuits, in one run: each measurement repeated REPS times, the tools interleaved (so a phase of
the shared machine slows all of them alike), the minimum kept; the ratios printed.
- EMT: ngspice on the netlist `ibrsim export` writes against `ibrsim simulate --engine emt`,
  Case 1 (1 s, 20 µs, the converter as the ideal current source): whole processes, and each
  tool's own timer (ngspice's "Total analysis time" from `rusage`, added to the bench's copy
  of the netlist; ibrsim's printed wall time of the engine).
- RMS: SciPy's solve_ivp (LSODA) on the ideal converter of eq. (13) against `ibrsim simulate`
  on cases/paper/fig12.toml (1 s, a 0.1 s fault), both at rtol 1e-6, atol 1e-6 (ibrsim's
  defaults); the SciPy time is the integration alone, in this process.
- CCT: a SciPy bisection on those runs (bracket [0.2, 0.4] s, to 1e-4 s) against
  `ibrsim cct` (to 1e-4 s, its default), whole process.
Usage: bench/peers.py [IBRSIM] [--reps N]"""
import os
import platform
import re
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "peers"))
if len(sys.argv) > 1 and not sys.argv[1].startswith("--"):
    os.environ["IBRSIM_BINARY"] = os.path.abspath(sys.argv[1])
import peers  # noqa: E402

REPS = int(sys.argv[sys.argv.index("--reps") + 1]) if "--reps" in sys.argv else 5
ICS = ["--set", "converter.gfl.emt_model=ideal_current_source"]


def machine():
    cpu = "?"
    with open("/proc/cpuinfo") as f:
        for line in f:
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    return f"{os.cpu_count()} cores, {cpu}, {platform.platform()}"


def main():
    if peers.NGSPICE is None:
        sys.exit("bench-peers: ngspice is not installed (scripts/install-deps.sh)")
    work = tempfile.mkdtemp(prefix="ibrsim-peers-")
    case1, fig12 = peers.case("case1"), peers.case("fig12")
    peers.ibrsim("export", case1, *ICS, "-o", "case1.cir", "--data", "spice.dat",
                 cwd=work)
    # The bench's copy also reports ngspice's own timer.
    cir = os.path.join(work, "case1.cir")
    with open(cir) as f:
        text = f.read()
    with open(cir, "w") as f:
        f.write(text.replace("\nquit\n", "\nrusage everything\nquit\n"))
    ideal = peers.IdealConverter(fig12)
    best = {}

    def keep(name, value):
        best[name] = min(best.get(name, float("inf")), value)

    for _ in range(REPS):
        # EMT
        t0 = time.perf_counter()
        p = subprocess.run([peers.NGSPICE, "-b", "case1.cir"], cwd=work, capture_output=True,
                           text=True, check=True)
        keep("ngspice process", time.perf_counter() - t0)
        m = re.search(r"Total analysis time \(seconds\) = ([0-9.eE+-]+)", p.stdout + p.stderr)
        if m:
            keep("ngspice own timer", float(m.group(1)))
        out, wall = peers.ibrsim("simulate", case1, "--engine", "emt", *ICS, "--out",
                                 os.path.join(work, "emt"))
        keep("ibrsim emt process", wall)
        keep("ibrsim emt own timer", float(re.search(r"([0-9.]+) s wall", out).group(1)))
        # RMS
        t0 = time.perf_counter()
        ideal.simulate(1.0, rtol=1e-6, atol=1e-6, duration=0.1)
        keep("scipy lsoda", time.perf_counter() - t0)
        out, wall = peers.ibrsim("simulate", fig12, "--out", os.path.join(work, "rms"))
        keep("ibrsim rms process", wall)
        keep("ibrsim rms own timer", float(re.search(r"([0-9.]+) s wall", out).group(1)))
        # CCT
        t0 = time.perf_counter()
        ideal.cct(0.2, 0.4, 1e-4, rtol=1e-6, atol=1e-6)
        keep("scipy cct bisection", time.perf_counter() - t0)
        _, wall = peers.ibrsim("cct", fig12)
        keep("ibrsim cct process", wall)

    print(f"machine: {machine()}")
    print(f"minimum of {REPS} interleaved repetitions, seconds")
    for k, v in best.items():
        print(f"  {k:24s} {v:9.4f}")
    print("ratios (peer / ibrsim; goals in docs/PERFORMANCE.md)")
    rows = [("EMT, whole processes", "ngspice process", "ibrsim emt process", 50),
            ("EMT, own timers", "ngspice own timer", "ibrsim emt own timer", None),
            # SciPy is timed inside a running interpreter: solver against solver is LSODA
            # against the engine's own timer (docs/PERFORMANCE.md); the process is item 4's.
            ("RMS, LSODA / own timer", "scipy lsoda", "ibrsim rms own timer", 10),
            ("RMS, LSODA / process", "scipy lsoda", "ibrsim rms process", None),
            ("CCT, bisection / process", "scipy cct bisection", "ibrsim cct process", 10)]
    for label, a, b, goal in rows:
        if a in best and b in best:
            r = best[a] / best[b]
            verdict = "" if goal is None else (f"  goal {goal}x: " + ("met" if r >= goal else "NOT met"))
            print(f"  {label:26s} {r:7.1f}x{verdict}")


if __name__ == "__main__":
    main()
