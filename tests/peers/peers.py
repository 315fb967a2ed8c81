"""Independent peers of the two engines, shared by the reference tests (tests/peers/) and the
benchmark that times them (bench/peers.py):
- ngspice runs the netlist `ibrsim export --format spice` writes (the EMT engine's circuit and
  converter control, studies/spice_export.h), and its results are metered here as the EMT
  engine meters its own (one-cycle moving averages of U, P, Q);
- the ideal converter of the paper's eq. (13) written again from SPEC.md alone, integrated with
  SciPy's solve_ivp: the pre-fault operating point, the on-fault and post-fault circuits as
  Thevenin equivalents, the PLL of eq. (1) and the traditional LVRT law of eq. (2) with the
  algebraic PCC voltage solved at every evaluation, and a CCT by bisection on it.
Nothing here calls the simulator's library: only its command-line program, as a user would."""
import csv
import math
import os
import shutil
import subprocess
import time
import tomllib

import numpy as np

SOURCE = os.environ.get("IBRSIM_SOURCE_DIR",
                        os.path.join(os.path.dirname(__file__), "..", ".."))
BINARY = os.path.abspath(os.environ.get("IBRSIM_BINARY", os.path.join(SOURCE, "build", "bin", "ibrsim")))
NGSPICE = shutil.which("ngspice")


def case(name):
    return os.path.join(SOURCE, "cases", "paper", name + ".toml")


def ibrsim(*args, cwd=None):
    """Runs the program; returns (stdout, wall time in s). Fails on a non-zero exit code."""
    t0 = time.perf_counter()
    p = subprocess.run([BINARY, *args], capture_output=True, text=True, cwd=cwd)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"ibrsim {' '.join(args)}: exit code {p.returncode}\n{p.stderr}")
    return p.stdout, wall


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return {name: np.array([float(r[i]) for r in rows[1:]]) for i, name in enumerate(rows[0])}


def read_wrdata(path):
    """ngspice `wrdata` with wr_singlescale and wr_vecnames: a header line, then columns."""
    with open(path) as f:
        names = f.readline().split()
        values = np.loadtxt(f)
    return {n.removeprefix("v(").removesuffix(")"): values[:, i] for i, n in enumerate(names)}


def scenario_bases(path):
    """(S_b in MVA, S_c/S_b, f in Hz) of a case file with one converter."""
    with open(path, "rb") as f:
        t = tomllib.load(f)
    (conv,) = t["converter"].values()
    return t["system"]["s_base_mva"], conv["s_mva"] / t["system"]["s_base_mva"], t["system"]["f_hz"]


def meter(x, h, f_hz):
    """The EMT engine's one-cycle meter (emt_engine.cc, Window) on a uniform grid of step h: the
    mean over the samples of the last period (span in [period, period + h))."""
    n = int(math.floor(1.0 / (f_hz * h) + 1e-9)) + 1
    c = np.concatenate(([0.0], np.cumsum(x)))
    out = np.empty_like(x)
    k = np.arange(len(x))
    lo = np.maximum(k + 1 - n, 0)
    out[:] = (c[k + 1] - c[lo]) / (k + 1 - lo)
    return out


def run_ngspice(scenario, overrides, workdir):
    """Exports the scenario, runs ngspice in batch mode; returns (series, ngspice wall time s):
    t_s, delta_deg and the metered u_pu, p_mw, q_mvar as the EMT engine reports them."""
    sets = [a for o in overrides for a in ("--set", o)]
    ibrsim("export", scenario, *sets, "-o", "case.cir", "--data", "spice.dat", cwd=workdir)
    t0 = time.perf_counter()
    p = subprocess.run([NGSPICE, "-b", "case.cir"], capture_output=True, text=True, cwd=workdir)
    wall = time.perf_counter() - t0
    if p.returncode != 0 or not os.path.exists(os.path.join(workdir, "spice.dat")):
        raise RuntimeError(f"ngspice failed ({p.returncode}):\n{p.stdout[-2000:]}\n{p.stderr}")
    return spice_series(read_wrdata(os.path.join(workdir, "spice.dat")), scenario), wall


def spice_series(d, scenario, h=20e-6):
    """ngspice's points (its own steps) interpolated onto a uniform grid of step h, then
    metered. Points less than 1 ns after the previous one are left out: after a breakpoint
    ngspice takes steps of 1e-13 s in which a behavioural source's discontinuity shows as a
    spike of up to 3e4 pu (Case 2 decoupled); over 1e-13 s it moves no state (δ_c agrees to
    0.05° through them), but interpolation onto the grid would carry it into the meters."""
    s_base, k, f_hz = scenario_bases(scenario)
    t_raw = d["time"]
    keep = np.append(np.diff(t_raw) > 1e-9, True)
    t = np.arange(0.0, t_raw[-1] + h / 2, h)
    ud, uq, i_d, i_q = (np.interp(t, t_raw[keep], d[n][keep]) for n in ("ud", "uq", "id", "iq"))
    d = {"delta": np.interp(t, t_raw[keep], d["delta"][keep])}
    u = np.hypot(ud, uq)
    p = k * s_base * (ud * i_d + uq * i_q)  # eq. (5)
    q = k * s_base * (uq * i_d - ud * i_q)
    return {"t_s": t, "delta_deg": np.degrees(d["delta"]), "u_pu": meter(u, h, f_hz),
            "p_mw": meter(p, h, f_hz), "q_mvar": meter(q, h, f_hz)}


def at(series, t):
    """The series' values at the instants t (linear interpolation)."""
    return {k: np.interp(t, series["t_s"], v) for k, v in series.items()}


# ---- The ideal converter of eq. (13), from SPEC.md -------------------------------------------

class IdealConverter:
    """One converter on the Fig. 1 network (grid U_g behind Z_g at the load bus, Z_l, Z_c to the
    PCC), faults at the load bus, read from a case file; all in system pu (converter currents
    times k = S_c/S_b). SPEC.md §2-§3 and §5: the converter is a current source whose PLL-frame
    current follows the traditional law of eq. (2) instantly (ideal: no lags), facing the
    Thevenin equivalent U_c = U'_g + Z_eq·I_c of eq. (3)."""

    def __init__(self, path):
        with open(path, "rb") as f:
            t = tomllib.load(f)
        (src,) = t["source"].values()
        (load,) = t["load"].values()
        (br,) = t["branch"].values()
        (conv,) = t["converter"].values()
        (fault,) = t["fault"].values()
        assert src["bus"] == load["bus"] == br["from"] == fault["bus"] and conv["bus"] == br["to"]
        z = lambda v: complex(v[0], v[1])  # noqa: E731
        self.ug = src["u_pu"] * np.exp(1j * math.radians(src.get("angle_deg", 0.0)))
        self.zg, self.zl, self.zc = z(src["z_pu"]), z(load["z_pu"]), z(br["z_pu"])
        self.zf = z(fault.get("z_pu", [0.0, 0.0])) if "z_ohm" not in fault else (
            z(fault["z_ohm"]) * t["system"]["s_base_mva"] / t["system"]["u_base_kv"] ** 2)
        self.k = conv["s_mva"] / t["system"]["s_base_mva"]
        self.i_max, self.i_d_ref = conv["i_max_pu"], conv["i_d_ref_pu"]
        assert conv.get("i_q_ref_pu", 0.0) == 0.0
        self.kp, self.ki = conv["pll"]["kp"], conv["pll"]["ki"]
        lv = conv["lvrt"]
        assert lv["strategy"] == "traditional" and lv.get("reference", "nominal") == "nominal"
        self.u_low, self.k_q = lv["u_low_pu"], lv["k_q"]
        self.start_s, self.duration_s = fault["start_s"], fault["duration_s"]

    def thevenin(self, faulted):
        """(U'_g, Z_eq) seen from the PCC: the grid and the load (and the fault) in parallel at
        the load bus, behind Z_c."""
        y = 1 / self.zg + 1 / self.zl
        if faulted:
            if abs(self.zf) < 1e-12:
                return 0j, self.zc
            y += 1 / self.zf
        return (self.ug / self.zg) / y, 1 / y + self.zc

    def law(self, u):
        """(I_cd, I_cq), converter pu: eq. (2) below U_low, the references above."""
        if u >= self.u_low:
            return self.i_d_ref, 0.0
        iq = -min(self.k_q * (self.u_low - u), self.i_max)
        return min(math.sqrt(max(self.i_max ** 2 - iq ** 2, 0.0)), self.i_d_ref), iq

    def _g(self, th, delta):
        ug, zeq = th
        rot = np.exp(1j * delta)

        def g(u):
            i_d, i_q = self.law(u)
            return abs(ug + zeq * self.k * complex(i_d, i_q) * rot) - u
        return g

    def roots(self, th, delta):
        """Every PCC voltage at PLL angle delta: the roots of g(U) = |U'_g + Z_eq·k·I(U)e^{jδ}| − U
        on [0, |U'_g| + |Z_eq|·k·I_max + 0.1], sampled on 2000 intervals and refined by Brent."""
        from scipy.optimize import brentq
        g = self._g(th, delta)
        ug, zeq = th
        grid = np.linspace(0.0, abs(ug) + abs(zeq) * self.k * self.i_max + 0.1, 2001)
        vals = [g(u) for u in grid]
        out = []
        for a, b, ga, gb in zip(grid[:-1], grid[1:], vals[:-1], vals[1:]):
            if ga == 0.0:
                out.append(a)
            elif ga * gb < 0.0:
                out.append(brentq(g, a, b, xtol=1e-15))
        return out

    def voltage(self, th, delta, u_guess, jump=False):
        """The PCC voltage |U_c| at PLL angle delta on the branch through u_guess: after a jump
        of the network (fault applied or cleared) the root nearest the voltage before it (SPEC.md
        §5's continuation); between jumps the root in the smallest bracket around the last
        voltage. No root there: the branch has ended, the paper's "no solution, leading to a loss
        of synchronization" (ArithmeticError)."""
        if jump:
            r = self.roots(th, delta)
            if not r:
                raise ArithmeticError(f"no PCC voltage at delta = {delta}")
            return min(r, key=lambda u: abs(u - u_guess))
        g = self._g(th, delta)
        for w in (1e-4, 1e-3, 1e-2, 0.05):
            a, b = max(u_guess - w, 0.0), u_guess + w
            ga, gb = g(a), g(b)
            if ga * gb <= 0:
                break
        else:
            raise ArithmeticError(f"the voltage branch ends near {u_guess} at delta = {delta}")
        from scipy.optimize import brentq
        return brentq(g, a, b, xtol=1e-15) if ga * gb < 0 else (a if ga == 0 else b)

    def u_cq(self, th, delta, u_guess):
        u = self.voltage(th, delta, u_guess)
        i_d, i_q = self.law(u)
        ug, zeq = th
        uc = (ug + zeq * self.k * complex(i_d, i_q) * np.exp(1j * delta)) * np.exp(-1j * delta)
        return uc.imag, u

    def operating_point(self):
        """δ_c0 with θ_v = 0 at the references: |U − Z_eq·k·I_ref| = |U'_g| (SPEC.md §5)."""
        ug, zeq = self.thevenin(False)
        i = self.k * complex(self.i_d_ref, 0.0)
        f = lambda u: abs(u - zeq * i) - abs(ug)  # noqa: E731
        a, b = abs(ug), abs(ug) + abs(zeq * i) + 1.0
        from scipy.optimize import brentq
        u = brentq(f, a * 0.5, b, xtol=1e-15)
        delta0 = np.angle(ug) - np.angle(u - zeq * i)
        return float(delta0), float(u)

    def simulate(self, t_end, rtol=1e-10, atol=1e-12, method="LSODA", duration=None,
                 stop_on_slip=False):
        """δ_c(t) over [0, t_end] with the fault from start_s for `duration` (default the
        file's): solve_ivp on [δ_c, x_i] piecewise over the pre-fault, on-fault and post-fault
        intervals. Returns (t, δ in rad) at 1 ms and whether synchronism was lost
        (|δ − δ_c0| ≥ π after clearing)."""
        from scipy.integrate import solve_ivp
        duration = self.duration_s if duration is None else duration
        delta0, u0 = self.operating_point()
        state = {"u": u0}

        def rhs(_t, y, th):
            uq, state["u"] = self.u_cq(th, y[0], state["u"])
            return [self.kp * uq + y[1], self.ki * uq]

        t_clear = self.start_s + duration
        pieces = [(0.0, self.start_s, False), (self.start_s, t_clear, True), (t_clear, t_end, False)]
        y = np.array([delta0, 0.0])
        ts, ds = [], []
        lost = False
        for a, b, faulted in pieces:
            if b <= a:
                continue
            th = self.thevenin(faulted)
            # The algebraic root after the jump: the new topology's voltage nearest the last.
            state["u"] = self.voltage(th, y[0], state["u"], jump=True)
            grid = np.arange(math.ceil(a * 1000 - 1e-9), math.floor(b * 1000 + 1e-9) + 1) / 1000
            events = None
            if stop_on_slip and not faulted and a > 0:
                ev = lambda _t, yy, _th: abs(yy[0] - delta0) - math.pi  # noqa: E731
                ev.terminal = True
                events = ev
            # The interval's end is always an output: the next interval starts from it.
            t_eval = np.union1d(grid[(grid >= a) & (grid <= b)], [b])
            sol = solve_ivp(rhs, (a, b), y, method=method, rtol=rtol, atol=atol, args=(th,),
                            t_eval=t_eval, events=events, max_step=1e-3)
            if not sol.success:
                raise ArithmeticError(sol.message)
            ts.append(sol.t)
            ds.append(sol.y[0])
            y = sol.y[:, -1]
            if events is not None and sol.status == 1:
                lost = True
                break
        t = np.concatenate(ts)
        d = np.concatenate(ds)
        keep = np.concatenate(([True], np.diff(t) > 0))  # an interval's end starts the next
        lost = lost or bool(np.any(np.abs(d[t > t_clear] - delta0) >= math.pi))
        return t[keep], d[keep], lost

    def cct(self, lo, hi, tol, t_after=1.0, **kw):
        """The critical clearing time by bisection on full runs (SPEC.md §5): `lo` must keep
        synchronism, `hi` lose it; stops when the bracket is narrower than tol."""
        def stable(dur):
            _, _, lost = self.simulate(self.start_s + dur + t_after, duration=dur,
                                       stop_on_slip=True, **kw)
            return not lost
        assert stable(lo) and not stable(hi)
        runs = 2
        while hi - lo > tol:
            m = 0.5 * (lo + hi)
            (lo, hi) = (m, hi) if stable(m) else (lo, m)
            runs += 1
        return lo, hi, runs
