#!/usr/bin/env python3
"""Writes docs/VALIDATION.md: the paper's numbers (SPEC.md §8) beside ibrsim's, from the
simulator's own output, so that the report can never drift from the code.

Usage: validate.py IBRSIM [--out docs/VALIDATION.md]
Runs `ibrsim analyze` and `ibrsim simulate` on cases/paper/ and `ibrsim powerflow` on
cases/matpower/; the power flow's independent reference (scripts/powerflow_reference.py) needs
numpy and scipy, the rest the standard library only.
"""
import csv
import json
import os
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
CASES = os.path.join(ROOT, "cases", "paper")
U_BASE_KV = 230.0


def run_json(cmd):
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError("%s failed (%d): %s" % (" ".join(cmd), p.returncode, p.stderr.strip()))
    return p.stdout


def run_dir(tmp, case, engine, sets):
    """Where simulate() writes the run of `case` with the overrides `sets` (a tuple)."""
    return os.path.join(tmp, case + "_" + engine + "_" + str(abs(hash(sets))))


def simulate(ibrsim, case, tmp, *sets, engine="rms"):
    out = run_dir(tmp, case, engine, sets)
    cmd = [ibrsim, "simulate", os.path.join(CASES, case + ".toml"), "--out", out, "--engine", engine]
    for s in sets:
        cmd += ["--set", s]
    run_json(cmd)
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)


def time_above(summary, out, level):
    """Seconds U_c spends above `level` after the last clearing, from the series of a run
    simulate() wrote to `out` and its summary."""
    t_clear = max(f["clearing_s"] for f in summary["faults"].values())
    with open(os.path.join(out, "timeseries.csv")) as f:
        rows = list(csv.reader(f))
    t, u = rows[0].index("t_s"), rows[0].index("u_pu")
    above, prev = 0.0, None
    for r in rows[1:]:
        tr, ur = float(r[t]), float(r[u])
        if prev is not None and tr > t_clear and prev[1] > level:
            above += tr - max(prev[0], t_clear)
        prev = (tr, ur)
    return above


def cct(ibrsim, case, criterion, *sets, engine="rms"):
    cmd = [ibrsim, "cct", os.path.join(CASES, case + ".toml"), "--criterion", criterion, "--tol-s", "1e-4",
           "--engine", engine]
    for s in sets:
        cmd += ["--set", s]
    return json.loads(run_json(cmd))


def analyze(ibrsim, case, *sets):
    cmd = [ibrsim, "analyze", os.path.join(CASES, case + ".toml")]
    for s in sets:
        cmd += ["--set", s]
    return json.loads(run_json(cmd))


def verdict(paper, ours):
    if ours is None:
        return None, "no value"
    dev = (ours - paper) / abs(paper)
    a = abs(dev)
    return dev, "agrees (≤ 10 %)" if a <= 0.10 else ("deviates (10–30 %)" if a <= 0.30 else "differs (> 30 %)")


def fmt(x, spec="{:.4g}"):
    return "—" if x is None else spec.format(x)


MATPOWER = os.path.join(ROOT, "cases", "matpower")
# MATPOWER's own printed runpf of case9 (its lib/t/pretty-printing/pp_pf_case9.txt).
MATPOWER_CASE9 = {"vm": [1.040, 1.025, 1.025, 1.026, 1.013, 1.032, 1.016, 1.026, 0.996],
                  "va": [0.000, 9.280, 4.665, -2.217, -3.687, 1.967, 0.728, 3.720, -3.989]}


def powerflow_section(ibrsim, w):
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import powerflow_reference as ref

    w("## AC power flow (`ibrsim powerflow`, Q limits off)")
    w("")
    w("Largest differences over all buses. *Independent solver*: `scripts/powerflow_reference.py`,")
    w("written separately (own reader, rectangular-coordinate Newton–Raphson, SciPy); MATPOWER itself")
    w("is not in Debian. *MATPOWER*: its printed solution of case9 (three decimals) and the solved")
    w("state stored in its case39.m (eight digits). The other case files store voltages that are not")
    w("a solution of their own data (published IEEE values to 3–4 digits, or another operating point).")
    w("")
    w("| Case | Buses | Newton iterations | vs independent solver (Vm, Va) | vs MATPOWER (Vm, Va) |")
    w("|---|---|---|---|---|")
    for name in ("case9", "case14", "case39", "case118", "case300", "case2383wp"):
        path = os.path.join(MATPOWER, name + ".m")
        j = json.loads(run_json([ibrsim, "powerflow", path, "--json", "--tol", "1e-10"]))
        vm = [b["vm_pu"] for b in j["buses"]]
        va = [b["va_deg"] for b in j["buses"]]
        mpc = ref.read_case(path)
        vm_ref, va_ref, _ = ref.reference_power_flow(mpc)
        dv = max(abs(a - b) for a, b in zip(vm, vm_ref))
        da = max(abs(a - b) for a, b in zip(va, va_ref))
        mp = "—"
        if name == "case9":
            mp = "%.1e pu / %.1e° (printed to 1e-3)" % (
                max(abs(a - b) for a, b in zip(vm, MATPOWER_CASE9["vm"])),
                max(abs(a - b) for a, b in zip(va, MATPOWER_CASE9["va"])))
        elif name == "case39":
            mp = "%.1e pu / %.1e° (stored)" % (
                max(abs(a - b) for a, b in zip(vm, mpc["bus"][:, 7])),
                max(abs(a - b) for a, b in zip(va, mpc["bus"][:, 8])))
        w("| %s | %d | %d | %.1e pu / %.1e° | %s |" % (name, len(vm), j["iterations"], dv, da, mp))
    w("")
    w("Goal: 1e-6 pu and 1e-4°. Case9 also equals Anderson & Fouad's published load flow (Fig. 2.19,")
    w("their bus numbers) at its printed precision (tests/unit/test_powerflow.cc).")


def main(argv):
    ibrsim = argv[1]
    out_path = argv[argv.index("--out") + 1] if "--out" in argv else os.path.join(ROOT, "docs", "VALIDATION.md")
    lines = []
    w = lines.append
    with tempfile.TemporaryDirectory() as tmp:
        c1t = simulate(ibrsim, "case1", tmp)
        c1d = simulate(ibrsim, "case1", tmp, "converter.gfl.lvrt.strategy=decoupled")
        e1t = simulate(ibrsim, "case1", tmp, engine="emt")
        e1d = simulate(ibrsim, "case1", tmp, "converter.gfl.lvrt.strategy=decoupled", engine="emt")
        c3t = simulate(ibrsim, "case3", tmp)
        c3d = simulate(ibrsim, "case3", tmp, "converter.gfl.lvrt.strategy=decoupled", "fault.f1.duration_s=0.224")
        c3d_same = simulate(ibrsim, "case3", tmp, "converter.gfl.lvrt.strategy=decoupled")
        e3t = simulate(ibrsim, "case3", tmp, engine="emt")
        e3d = simulate(ibrsim, "case3", tmp, "converter.gfl.lvrt.strategy=decoupled", "fault.f1.duration_s=0.224",
                       engine="emt")
        # The cross-engine comparison at equal settings (Cases 2 and 3; Case 3 with the RMS
        # engine's third-order motor, the phasor counterpart of EMT's fifth-order one).
        xsets = {"2": ("case2", []),
                 "2, activation at clearing": ("case2", ["converter.gfl.lvrt.activation=at_clearing"]),
                 "2, U_low against nominal": ("case2", ["converter.gfl.lvrt.reference=nominal"]),
                 "3 (third-order motor in RMS)": ("case3", []),
                 "3, first-order motor in RMS": ("case3", ["motor.im.model=first_order"])}
        xeng = {}
        for label, (case, sets) in xsets.items():
            for st in ("traditional", "decoupled"):
                for eng in ("rms", "emt"):
                    xeng[(label, st, eng)] = simulate(ibrsim, case, tmp, *sets,
                                                      "converter.gfl.lvrt.strategy=" + st, engine=eng)
        c2 = {}
        for kp in ("200", "20"):
            for st in ("traditional", "decoupled"):
                c2[(kp, st)] = simulate(ibrsim, "case2", tmp, "converter.gfl.pll.kp=" + kp,
                                        "converter.gfl.lvrt.strategy=" + st)
        an = {c: analyze(ibrsim, c) for c in ("case1", "case2", "fig6", "fig7", "fig8")}
        cct2 = {(kp, st): cct(ibrsim, "case2", "synchronism", "converter.gfl.pll.kp=" + kp,
                              "converter.gfl.lvrt.strategy=" + st)
                for kp in ("200", "20") for st in ("traditional", "decoupled")}
        cct2_nominal = {st: cct(ibrsim, "case2", "synchronism", "converter.gfl.lvrt.reference=nominal",
                                "converter.gfl.lvrt.strategy=" + st)
                        for st in ("traditional", "decoupled")}
        ecct2_nominal = {st: cct(ibrsim, "case2", "synchronism", "converter.gfl.lvrt.reference=nominal",
                                 "converter.gfl.lvrt.strategy=" + st, engine="emt")
                         for st in ("traditional", "decoupled")}
        cct3 = {st: cct(ibrsim, "case3", "lvrt-curve:gbt19963", "converter.gfl.lvrt.strategy=" + st)
                for st in ("traditional", "decoupled")}
        ecct2 = {(kp, st): cct(ibrsim, "case2", "synchronism", "converter.gfl.pll.kp=" + kp,
                               "converter.gfl.lvrt.strategy=" + st, engine="emt")
                 for kp in ("200", "20") for st in ("traditional", "decoupled")}
        ecct3 = {st: cct(ibrsim, "case3", "lvrt-curve:gbt19963", "converter.gfl.lvrt.strategy=" + st, engine="emt")
                 for st in ("traditional", "decoupled")}
        cct3_1st = {st: cct(ibrsim, "case3", "lvrt-curve:gbt19963", "converter.gfl.lvrt.strategy=" + st,
                            "motor.im.model=first_order")
                    for st in ("traditional", "decoupled")}
        cct12 = {st: cct(ibrsim, "fig12", "synchronism", "converter.gfl.lvrt.strategy=" + st)
                 for st in ("traditional", "decoupled")}
        an["case2_kp200"] = analyze(ibrsim, "case2", "converter.gfl.pll.kp=200")

    w("# Validation: the paper's numbers beside ibrsim's")
    w("")
    w("Generated by `scripts/validate.py` (`make validate`, also part of `make run`) from the")
    w("simulator's own output; do not edit by hand. The paper's numbers are EMT (PSCAD/EMTDC);")
    w("ours come from the RMS engine (and, where it runs, the EMT engine) with the inner dynamics")
    w("calibrated once on Case 1")
    w("(`docs/MODEL.md` §7) and used unchanged in every case. Verdicts: *agrees* within 10 %,")
    w("*deviates* 10–30 %, *differs* beyond 30 %. The direction column says whether the")
    w("traditional-versus-decoupled ordering is the paper's.")
    w("")
    w("## Time-domain numbers (`SPEC.md` §8)")
    w("")
    w("| Case | Quantity | Strategy | Paper | ibrsim (RMS) | Deviation | Verdict | Direction | ibrsim (EMT) | EMT deviation |")
    w("|---|---|---|---|---|---|---|---|---|---|")

    def row(case, qty, strategy, paper, ours, unit="", direction="", emt=None):
        dev, v = verdict(paper, ours)
        edev, _ = verdict(paper, emt)
        w("| %s | %s | %s | %s%s | %s%s | %s | %s | %s | %s | %s |" % (
            case, qty, strategy, fmt(paper), unit, fmt(ours), unit if ours is not None else "",
            "—" if dev is None else "%+.1f %%" % (100 * dev), v, direction,
            "—" if emt is None else fmt(emt) + unit, "—" if edev is None else "%+.1f %%" % (100 * edev)))

    def same_order(p_t, p_d, o_t, o_d):
        if o_t is None or o_d is None:
            return "—"
        return "same" if (p_t > p_d) == (o_t > o_d) else "**reversed**"

    for key, qty, unit, pt, pd in (("max_voltage_pu_post", "max U_c after clearing", " pu", 1.246, 1.182),
                                  ("max_q_mvar_post", "max Q_c after clearing", " MVAr", 82.24, 46.34),
                                  ("q_zero_time_s", "Q_c back to zero after clearing", " s", 0.075, 0.043)):
        d = same_order(pt, pd, c1t[key], c1d[key])
        row(1, qty, "traditional", pt, c1t[key], unit, d, e1t[key])
        row(1, qty, "decoupled", pd, c1d[key], unit, d, e1d[key])
    def no_cct(x):
        return "none below 1 s" if x is None else "%.4g s" % x

    cct_rows = [("K_p = 20 (the case)", cct2[("20", "traditional")], cct2[("20", "decoupled")],
                 ecct2[("20", "traditional")], ecct2[("20", "decoupled")]),
                ("K_p = 20, U_low against nominal", cct2_nominal["traditional"], cct2_nominal["decoupled"],
                 ecct2_nominal["traditional"], ecct2_nominal["decoupled"]),
                ("K_p = 200 (Table II)", cct2[("200", "traditional")], cct2[("200", "decoupled")],
                 ecct2[("200", "traditional")], ecct2[("200", "decoupled")])]
    for label, tr, de, etr, ede in cct_rows:
        t2, d2, et2, ed2 = tr["cct_s"], de["cct_s"], etr["cct_s"], ede["cct_s"]
        larger = d2 is None or (t2 is not None and d2 > t2 + 2e-4)
        # Equal when the PLL slips on the fault before the decoupled law's activation delay.
        equal = d2 is not None and t2 is not None and abs(d2 - t2) <= 2e-4
        direction = "same" if larger else ("—" if equal else "**reversed**")
        row(2, "critical clearing time, " + label, "traditional", 0.144, t2, " s", direction, et2)
        w("| 2 | critical clearing time, %s | decoupled | (larger) | %s | — | %s | %s | %s | — |" % (
            label, no_cct(d2),
            "larger, as the paper says" if larger else (
                "equal: the PLL slips on the fault, before the activation delay" if equal else "smaller"),
            direction, no_cct(ed2)))
    t3, d3 = cct3["traditional"]["cct_s"], cct3["decoupled"]["cct_s"]
    et3, ed3 = ecct3["traditional"]["cct_s"], ecct3["decoupled"]["cct_s"]
    d = same_order(0.180, 0.224, t3, d3)
    row(3, "longest fault meeting the LVRT curve (GB/T 19963.1)", "traditional", 0.180, t3, " s", d, et3)
    row(3, "longest fault meeting the LVRT curve (GB/T 19963.1)", "decoupled", 0.224, d3, " s", d, ed3)
    if t3 and d3:
        w("| 3 | gain of the decoupled law | | +24.4 %% | %+.1f %% | | | | %s | — |" % (
            100 * (d3 / t3 - 1), "%+.1f %%" % (100 * (ed3 / et3 - 1)) if et3 and ed3 else "—"))
    u3t, u3d = c3t["min_voltage_pu_post"], c3d["min_voltage_pu_post"]
    d = same_order(100 / U_BASE_KV, 166 / U_BASE_KV, u3t, u3d)
    row(3, "U_c at the start of recovery (min after clearing)", "traditional, 0.180 s", 100 / U_BASE_KV, u3t, " pu", d,
        e3t["min_voltage_pu_post"])
    row(3, "U_c at the start of recovery (min after clearing)", "decoupled, 0.224 s", 166 / U_BASE_KV, u3d, " pu", d,
        e3d["min_voltage_pu_post"])
    # Cases 4 and 5: the modified IEEE 9-bus system (docs/MODEL.md §15 for the decisions).
    c45 = {(c, st, eng): simulate(ibrsim, c, tmp, "converter.gfl.lvrt.strategy=" + st, engine=eng)
           for c in ("case4", "case5") for st in ("traditional", "decoupled") for eng in ("rms", "emt")}
    r4t, r4d = c45[("case4", "traditional", "rms")], c45[("case4", "decoupled", "rms")]
    e4t, e4d = c45[("case4", "traditional", "emt")], c45[("case4", "decoupled", "emt")]
    dd = "same" if r4t["delta_change_on_fault_deg"] > 0 else "**reversed**"
    row(4, "δ_c change during fault", "traditional", 27.0, r4t["delta_change_on_fault_deg"], "°", dd,
        e4t["delta_change_on_fault_deg"])
    d = same_order(0.674, 0.848, r4t["min_voltage_pu_post"], r4d["min_voltage_pu_post"])
    row(4, "lowest U_c after the overvoltage (min after clearing)", "traditional", 0.674,
        r4t["min_voltage_pu_post"], " pu", d, e4t["min_voltage_pu_post"])
    row(4, "lowest U_c after the overvoltage (min after clearing)", "decoupled", 0.848,
        r4d["min_voltage_pu_post"], " pu", d, e4d["min_voltage_pu_post"])
    r5t, r5d = c45[("case5", "traditional", "rms")], c45[("case5", "decoupled", "rms")]
    e5t, e5d = c45[("case5", "traditional", "emt")], c45[("case5", "decoupled", "emt")]
    d = same_order(1.530, 1.222, r5t["max_voltage_pu_post"], r5d["max_voltage_pu_post"])
    row(5, "max U_c", "traditional", 1.530, r5t["max_voltage_pu_post"], " pu", d, e5t["max_voltage_pu_post"])
    row(5, "max U_c", "decoupled", 1.222, r5d["max_voltage_pu_post"], " pu", d, e5d["max_voltage_pu_post"])
    w("")
    w("Cases 4 and 5 (`cases/paper/case4.toml`, `case5.toml`; decisions in `docs/MODEL.md` §15: Z_7")
    w("replaces the transformer T2 and is read on the converter's 200 MVA base, without which the")
    w("converter has no operating point above 0.78 pu; I_cq,ref = 0; 50 Hz; Case 3's motor). Case 4")
    w("shows the paper's directions: δ_c rises on the fault (%.1f° RMS, %.1f° EMT against +27°: our" % (
        r4t["delta_change_on_fault_deg"], e4t["delta_change_on_fault_deg"]))
    w("remote fault is deeper in angle than the paper's), and the decoupled law keeps the voltage")
    w("higher after the overvoltage. Case 5 is nearby in our model too (δ_c falls, %.1f°), but its" % (
        r5t["delta_change_on_fault_deg"]))
    early = simulate(ibrsim, "case5", tmp, "converter.gfl.lvrt.strategy=decoupled",
                     "converter.gfl.lvrt.activation_delay_s=0.05")
    above = {st: time_above(c45[("case5", st, "rms")],
                            run_dir(tmp, "case5", "rms", ("converter.gfl.lvrt.strategy=" + st,)), 1.1)
             for st in ("traditional", "decoupled")}
    w("overvoltage is not the paper's. Its peak is the first cycle after clearing, set by the")
    w("converter's delays before either law acts (the paper's own words for that spike), so both")
    w("laws give about the same peak (%.4f / %.4f pu RMS). The decoupled law's activation (0.1 s" % (
        r5t["max_voltage_pu_post"], r5d["max_voltage_pu_post"]))
    w("after LVRT entry, as in every case) comes just after the 0.1 s fault has cleared; from then")
    w("on it holds Q_c near zero, and U_c stays above 1.1 pu for %.1f ms against %.1f ms under the" % (
        1e3 * above["decoupled"], 1e3 * above["traditional"]))
    w("traditional law (RMS). The paper's traditional law rises further, to 1.530 pu, through the")
    w("voltage-angle coupling; ours does not: δ_c falls by only %.1f° on fault, so the PLL error" % (
        -r5t["delta_change_on_fault_deg"]))
    w("after it is small. With the compensation active before clearing (`activation_delay_s` = 0.05 s) the")
    w("decoupled peak is %.3f pu (RMS), the paper's direction; the paper's PSCAD timing is not" % (
        early["max_voltage_pu_post"]))
    w("known. Not tuned per case: the same delay is kept.")
    # The coupling's size: the PLL's drift on the fault, driven by u_q = R·I_cq of the
    # converter's own current through the resistance between it and the fault.
    fast = {st: simulate(ibrsim, "case5", tmp, "converter.gfl.lvrt.strategy=" + st,
                         "converter.gfl.pll.ki=1000") for st in ("traditional", "decoupled")}
    w("")
    w("What sets the coupling is the PLL's drift on the fault. With the fault's voltage near zero,")
    w("the converter's own current through the resistance towards the fault drives the PLL's")
    w("u_q ≈ R·I_max, and its angle moves by about (K_p·t + K_i·t²/2)·R·I_max: Case 5 (R_7 = 0.05 pu,")
    w("I_max = 1.2 pu, K_p = 20, K_i = 500, 0.1 s) about 15°, Case 1 (0.1 pu, 1.0 pu, 20, 1 000,")
    w("0.15 s) about 80° (ours: %.1f° and %.1f°). With Case 1's K_i = 1 000 in Case 5, a sensitivity" % (
        r5t["delta_change_on_fault_deg"], c1t["delta_change_on_fault_deg"]))
    w("run and not the case, δ_c falls by %.1f° and the peak is %.4f pu traditional against %.4f pu" % (
        -fast["traditional"]["delta_change_on_fault_deg"], fast["traditional"]["max_voltage_pu_post"],
        fast["decoupled"]["max_voltage_pu_post"]))
    w("decoupled: the paper's order, which needs a drift larger than Table IV's gains give here.")
    # Nor do the calibrated inner dynamics decide it: the same values in Case 5, both laws, both
    # engines, over a neighbourhood of the calibrated point (docs/MODEL.md §9).
    grid = [(tm, ti, td) for tm in (0.001, 0.002, 0.004) for ti in (0.005, 0.007, 0.010)
            for td in (0.0, 0.0015, 0.003)]

    def peak(args):
        (tm, ti, td), st, eng = args
        return simulate(ibrsim, "case5", tmp, "converter.gfl.lvrt.strategy=" + st,
                        "converter.gfl.dynamics.measurement_tau_s=%g" % tm,
                        "converter.gfl.dynamics.current_tau_s=%g" % ti,
                        "converter.gfl.dynamics.delay_s=%g" % td, engine=eng)["max_voltage_pu_post"]

    jobs = [(p, st, eng) for p in grid for st in ("traditional", "decoupled") for eng in ("rms", "emt")]
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        peaks = dict(zip(jobs, pool.map(peak, jobs)))
    gap = {eng: [peaks[(p, "traditional", eng)] - peaks[(p, "decoupled", eng)] for p in grid]
           for eng in ("rms", "emt")}
    w("")
    w("Nor do the inner dynamics calibrated on Case 1 decide it. Over the %d points T_m ∈ {1, 2, 4} ms," % len(grid))
    w("T_i ∈ {5, 7, 10} ms, T_d ∈ {0, 1.5, 3} ms about the calibrated one, the traditional peak minus the")
    w("decoupled one is %+.3f to %+.3f pu in RMS (positive at %d points) and %+.3f to %+.3f pu in EMT" % (
        min(gap["rms"]), max(gap["rms"]), sum(g > 0 for g in gap["rms"]), min(gap["emt"]), max(gap["emt"])))
    w("(positive at %d); the paper's is %+.3f pu. The two laws' peaks differ by a few hundredths" % (
        sum(g > 0 for g in gap["emt"]), 1.530 - 1.222))
    w("whatever the delays, in either order, and the traditional peak stays at %.3f–%.3f pu (RMS)," % (
        min(peaks[(p, "traditional", "rms")] for p in grid), max(peaks[(p, "traditional", "rms")] for p in grid)))
    w("far from 1.530 pu: the paper's gap is not a matter of the converter's delays in this model.")
    w("")
    w("Case 1 in full (calibrated dynamics), RMS and EMT:")
    w("")
    w("| metric | traditional RMS | traditional EMT | decoupled RMS | decoupled EMT |")
    w("|---|---|---|---|---|")
    v = lambda x: x if isinstance(x, str) else fmt(x)
    for k in ("delta_change_on_fault_deg", "max_voltage_pu_post", "min_voltage_pu_post", "max_q_mvar_post",
              "min_q_mvar_post", "min_p_mw_post", "q_zero_time_s", "recovery_time_s", "synchronism"):
        w("| `%s` | %s | %s | %s | %s |" % (k, v(c1t[k]), v(e1t[k]), v(c1d[k]), v(e1d[k])))
    w("")
    w("Cases 2 and 3, RMS against EMT at equal settings (the cross-engine tests use 3° on the δ_c")
    w("change and 5 % on the peak voltage, the latter while synchronism is kept; EMT always uses its")
    w("fifth-order motor):")
    w("")
    w("| Case | strategy | δ_c change on fault RMS / EMT (deg) | max U_c post RMS / EMT (pu) | max U_dc RMS / EMT (pu) | synchronism RMS / EMT | agree |")
    w("|---|---|---|---|---|---|---|")
    for (label, st, eng), r in xeng.items():
        if eng != "rms":
            continue
        e = xeng[(label, st, "emt")]
        dd = abs(r["delta_change_on_fault_deg"] - e["delta_change_on_fault_deg"])
        du = abs(r["max_voltage_pu_post"] - e["max_voltage_pu_post"]) / r["max_voltage_pu_post"]
        # After a pole slip the peak voltage is that of whichever slip cycle is largest: not compared.
        ok = dd <= 3.0 and (du <= 0.05 or r["synchronism"] == "lost") and r["synchronism"] == e["synchronism"]
        w("| %s | %s | %s / %s | %s / %s | %s / %s | %s / %s | %s |" % (
            label, st, fmt(r["delta_change_on_fault_deg"], "{:.1f}"), fmt(e["delta_change_on_fault_deg"], "{:.1f}"),
            fmt(r["max_voltage_pu_post"]), fmt(e["max_voltage_pu_post"]), fmt(r.get("max_udc_pu")),
            fmt(e.get("max_udc_pu")), r["synchronism"], e["synchronism"], "yes" if ok else "**no**"))
    w("")
    w("Case 3, longest fault meeting GB/T 19963.1 with the paper's first-order motor in the RMS engine: "
      "%s s (traditional), %s s (decoupled): without rotor flux dynamics the motor rides through far longer faults."
      % (fmt(cct3_1st["traditional"]["cct_s"]), fmt(cct3_1st["decoupled"]["cct_s"])))
    w("")
    w("Case 3 at equal fault duration (0.180 s): traditional min U_c %s pu, max U_dc %s pu; decoupled min U_c %s pu, max U_dc %s pu."
      % (fmt(c3t["min_voltage_pu_post"]), fmt(c3t["max_udc_pu"]), fmt(c3d_same["min_voltage_pu_post"]), fmt(c3d_same["max_udc_pu"])))
    w("At the paper's durations (0.180 s / 0.224 s): max U_dc %s / %s pu (the paper: higher under the traditional law even with the shorter fault)."
      % (fmt(c3t["max_udc_pu"]), fmt(c3d["max_udc_pu"])))
    w("")
    w("Case 2 at the paper's 0.144 s (the stated CCT), both readings of Table II's K_p (the dip")
    w("measured against the pre-fault voltage):")
    w("")
    w("| K_p | strategy | δ_c change on fault (deg) | synchronism | min U_c post (pu) | max U_c post (pu) |")
    w("|---|---|---|---|---|---|")
    for (kp, st), s in c2.items():
        w("| %s | %s | %s | %s | %s | %s |" % (kp, st, fmt(s["delta_change_on_fault_deg"], "{:.1f}"), s["synchronism"],
                                              fmt(s["min_voltage_pu_post"]), fmt(s["max_voltage_pu_post"])))
    w("")
    w("Fig. 12 circuit, ideal converter (`cases/paper/fig12.toml`, the decoupled law switching at")
    w("clearing): CCT %s s (traditional), %s s (decoupled); the paper states only that the"
      % (fmt(cct12["traditional"]["cct_s"]), fmt(cct12["decoupled"]["cct_s"])))
    w("decoupled domain, and so the CCT, is larger.")
    area5 = {}
    for st in ("traditional", "decoupled"):
        with tempfile.TemporaryDirectory() as dtmp:
            j = json.loads(run_json([ibrsim, "domain", os.path.join(CASES, "case5.toml"), "--out", dtmp,
                                     "--set", "converter.gfl.lvrt.strategy=" + st,
                                     "--set", "converter.gfl.lvrt.activation=at_clearing"]))
        area5[st] = j["area_fraction"]
    w("On the modified 9-bus system (Case 5, the machines as fixed sources E′ behind x′_d, the")
    w("decoupled law switching at clearing) the post-fault domain's area fraction is %.3f" % area5["traditional"])
    w("(traditional) against %.3f (decoupled) in the window ±180° × ±60 rad/s: larger under the" % area5["decoupled"])
    w("decoupled law here too.")
    w("")
    w("## Section III analysis")
    w("")
    w("| Item | Paper | ibrsim | Verdict |")
    w("|---|---|---|---|")
    th = an["fig6"]["thevenin"]["pre_fault"]
    w("| Fig. 6 Thevenin U'_g | 0.9214 − j0.3544 | %.4f %+.4fj | %s |" % (
        th["u_pu"][0], th["u_pu"][1], "agrees" if abs(th["u_pu"][0] - 0.9214) < 5e-5 and abs(th["u_pu"][1] + 0.3544) < 5e-5 else "differs"))
    w("| Fig. 6 Thevenin Z_eq | 0.0644 + j0.3675 | %.4f %+.4fj | %s |" % (
        th["z_pu"][0], th["z_pu"][1], "agrees" if abs(th["z_pu"][0] - 0.0644) < 5e-5 and abs(th["z_pu"][1] - 0.3675) < 5e-5 else "differs"))
    for case, cls, trend in (("case1", "nearby", "decrease"), ("case2", "remote", "increase"),
                             ("fig6", "remote", "increase"), ("fig7", "nearby", "decrease")):
        f = an[case]["fault"]
        ok = f["class"] == cls and f["delta_trend"] == trend
        w("| %s fault class, δ_c trend | %s, %s | %s, %s | %s |" % (case, cls, trend, f["class"], f["delta_trend"], "agrees" if ok else "differs"))
    for case, tend in (("case1", "high_voltage"), ("fig6", "low_voltage"), ("fig7", "high_voltage"),
                       ("case2", "low_voltage")):
        got = an[case]["tendency"]
        v = "agrees" if got == tend else (
            "agrees, and adds the DC-link risk (P_c far below ideal)"
            if tend == "low_voltage" and got == "low_voltage_and_dc_overvoltage" else "differs")
        w("| %s tendency (Table I) | %s | %s | %s |" % (case, tend, got, v))
    crit = an["fig8"]["critical_delta_deg"]
    other = [c for c in crit if abs(c - an["fig8"]["pre_fault"]["delta_deg"]) > 1e-6]
    if other:
        dev = other[0] - (-156.01)
        w("| Fig. 8 δ_c,cr of eq. (7) | −156.01° | %.2f° | %+.2f° (motor rating, inertia and loading are our choice) |"
          % (other[0], dev))
    w("")
    powerflow_section(ibrsim, w)
    w("")
    w("## Known reasons for the deviations")
    w("")
    w("- **Engine.** The paper's numbers are EMT (PSCAD). Our EMT engine's averaged converter is a")
    w("  voltage source behind its filter with dq current PIs tuned to the calibrated current lag and a")
    w("  fast current limit, on the same control code as the RMS engine; its faults interrupt at each")
    w("  phase's current zero. It agrees with the RMS engine on Case 1, on Case 2 under the")
    w("  traditional law and in the CCT, and on Case 3 against the RMS engine's third-order motor.")
    w("- **Metric windows.** In both engines the post-clearing extremes of U, P and Q are one-cycle")
    w("  meter readings from one cycle after the fault is gone (docs/MODEL.md §10): a phasor's jump at")
    w("  a switching is not a measurable peak. The decoupled law's Q_c peak in Case 1 is such a spike")
    w("  (about 37 MVAr in the RMS engine's phasor for under 5 ms), which a one-cycle meter reads as")
    w("  about 19 MVAr (RMS) / 26 MVAr (EMT) against the paper's 46.34 MVAr: the paper's meter is not")
    w("  given, and the instantaneous values (`timeseries.csv`) remain for any other reading. The")
    w("  traditional law's peaks last tens of milliseconds and move by 2–3 %.")
    w("- **Case 2, decoupled, RMS vs EMT.** The decoupled law acts during the bolted fault after its")
    w("  activation (0.1 s into the fault; from the fault's start when U_low is read against the")
    w("  nominal voltage, the converter then being in LVRT before the fault), where it has no")
    w("  equilibrium (eq. 11): the PCC voltage phasor")
    w("  turns continuously and runs at about 73–77 Hz, where a 60 Hz phasor network's reactances are")
    w("  20–25 % too small. The RMS engine with Z_c and Z_g scaled to 75 Hz gives a δ_c change of")
    w("  10.7° against EMT's 11.4° (docs/MODEL.md §7): here the EMT engine is the reference. With the")
    w("  activation at clearing the on-fault trajectories agree, but 0.144 s is past the EMT")
    w("  engine's critical clearing time for that law (0.136 s against 0.154 s RMS): its fault")
    w("  interrupts at each phase's current zero, up to half a cycle after the clearing instant, and")
    w("  the decoupled law switches once the fault is gone, from a state further along.")
    w("- **Case 3, motor model.** The paper's first-order motor keeps its rotor flux at the")
    w("  steady-state value; a flux model (the RMS engine's third order, EMT's fifth order, PSCAD's)")
    w("  loses it during the fault and rides through much shorter faults, so Case 3 is run with the")
    w("  flux models in both engines (the first-order rows above show the difference).")
    w("- **Inner dynamics.** PSCAD's current control, filters and delays are not given; our")
    w("  first-order measurement lag, two-stage delay and first-order current lag, calibrated on")
    w("  Case 1, cannot bring the traditional Q_c peak down to 82 MVAr nor the decoupled Q_c-zero")
    w("  time up to 43 ms (`docs/MODEL.md` §7). The orderings traditional-versus-decoupled are the paper's.")
    w("- **Case 2, pre-fault voltage.** With Table II's data the converter's pre-fault voltage is")
    w("  %.3f pu, below U_low = 0.9. Read against the nominal voltage the converter would be in LVRT" % an["case2"]["pre_fault"]["u_pu"])
    w("  before the fault and the decoupled timer would have expired when the fault starts; the")
    w("  paper's argument (the on-fault trajectories of both laws are the same) assumes it is not.")
    w("  `case2.toml` measures the dip against the pre-fault voltage, as grid codes define dynamic")
    w("  voltage support (VDE-AR-N 4120, ENTSO-E RfG; docs/MODEL.md §3): no LVRT before the fault,")
    w("  the timer armed by the dip, the recovery band around the pre-fault voltage. The law relative")
    w("  to it injects less reactive current into the remote fault (I_cq = −0.46 against −0.63 pu), so")
    w("  the PLL turns further and the traditional CCT is 11 % below the paper's (0.1425 s, within")
    w("  1 %, with the nominal reading, a row of the table); the decoupled CCT is now finite and")
    w("  about twice the traditional one, larger as the paper says.")
    w("- **Case 2, K_p.** The Fig. 12 reading K_p = 20 reproduces the stated CCT of 0.144 s (see the")
    w("  table); with Table II's K_p = 200 the traditional PLL runs away during the fault (about two")
    w("  full turns in 0.144 s) and the CCT is several times shorter. We take this as evidence that")
    w("  Case 2 used K_p = 20 (SPEC.md §7), which `case2.toml` now ships; K_p = 200 is a variant.")
    w("- **Case 3, LVRT curve.** The paper does not name its curve; we use GB/T 19963.1-2021 (the")
    w("  authors' grid code) and require the recovery, the voltage from clearing on, to stay above it.")
    w("- **Case 3, motor.** Rating, inertia and loading are not in the paper. Ours: 400 MVA, 200 MW,")
    w("  constant torque, and H = 1.58 s calibrated once so that the EMT engine's fifth-order motor")
    w("  rides through exactly the paper's 0.180 s traditional fault (`scripts/calibrate_motor.py`,")
    w("  docs/MODEL.md §9); the traditional EMT row above is therefore a calibration, not a")
    w("  prediction, and the decoupled row is the prediction. The RMS engine runs Case 3 with the")
    w("  third-order motor for the same reason.")
    text = "\n".join(lines) + "\n"
    os.makedirs(os.path.dirname(out_path), exist_ok=True)
    with open(out_path, "w") as f:
        f.write(text)
    print("wrote " + os.path.relpath(out_path))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
