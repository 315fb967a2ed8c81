#!/usr/bin/env python3
"""The RMS engine's two network formulations on one scenario (issue #25): every machine angle
and converter angle of the ports' (dense, Kron-reduced) and the buses' (sparse) runs side by
side, the largest difference over the run, and the engine times.

  scripts/compare_rms_formulations.py BUILD/bin/ibrsim SCENARIO [--set KEY=VALUE ...]

e.g. cases/examples/case2383wp_dynamic.toml (the ports' run takes seconds there).
"""
import os
import re
import subprocess
import sys
import tempfile

import pandas as pd


def run(binary, scenario, network, sets, out):
    args = [binary, "simulate", scenario, "--out", out, "--set", f"simulation.rms_network={network}"]
    for s in sets:
        args += ["--set", s]
    p = subprocess.run(args, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"{network}: exit {p.returncode}: {p.stderr[:400]}")
    wall = float(re.search(r"([0-9.]+) s wall", p.stdout).group(1))
    return pd.read_csv(os.path.join(out, "timeseries.csv")), wall


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    binary, scenario = sys.argv[1], sys.argv[2]
    sets = [a for a in sys.argv[3:] if a != "--set"]
    with tempfile.TemporaryDirectory() as tmp:
        ports, w_ports = run(binary, scenario, "ports", sets, os.path.join(tmp, "p"))
        buses, w_buses = run(binary, scenario, "buses", sets, os.path.join(tmp, "b"))
    angles = [c for c in ports.columns if c.endswith(".delta_deg")]
    diff = (ports[angles] - buses[angles]).abs().max().sort_values(ascending=False)
    print(f"{scenario}: {len(angles)} angles, {len(ports)} rows")
    print(f"engine: ports {w_ports:.3f} s, buses {w_buses:.3f} s")
    print(f"largest angle difference: {diff.iloc[0]:.2e} deg ({diff.index[0]})")
    for name, d in diff.head(5).items():
        print(f"  {name:24s} {d:.2e} deg")


if __name__ == "__main__":
    main()
