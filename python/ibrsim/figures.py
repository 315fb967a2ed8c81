"""The paper's figures that carry data, from ibrsim's own results.

    python3 -m ibrsim.figures OUT_DIR [--only fig13 fig15 ...] [--cases DIR]

writes OUT_DIR/figNN.png and OUT_DIR/figNN.svg for Figs. 3, 6, 7, 8, 12, 13, 14, 15 and 17
(the modified IEEE 9-bus system, Cases 4 and 5), and the heat maps of the sweeps in
cases/studies (sweep_case2_cct, sweep_case1_peak), and Case 1's small-signal root loci and SCR ×
PLL-bandwidth map (smallsignal_root_locus, smallsignal_scr_map). Where the paper shows both LVRT
strategies, both are drawn; the paper's stated values are marked where it states them.
"""
import argparse
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import load  # noqa: E402

TRAD = {"color": "tab:blue", "label": "traditional LVRT"}
DEC = {"color": "tab:orange", "label": "decoupled LVRT"}
PAPER = {"color": "black", "marker": "x", "linestyle": "none", "markersize": 8}
U_BASE_KV = 230.0


def _cases_dir():
    here = os.path.dirname(os.path.abspath(__file__))
    for cand in (os.path.join(here, "..", "..", "cases", "paper"),
                 os.path.join(here, "..", "..", "..", "cases", "paper"),
                 os.path.join(os.getcwd(), "cases", "paper")):
        if os.path.isdir(cand):
            return os.path.normpath(cand)
    raise FileNotFoundError("cannot find cases/paper; pass --cases DIR")


def _save(fig, out_dir, name):
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    for ext in ("png", "svg"):
        p = os.path.join(out_dir, "%s.%s" % (name, ext))
        fig.savefig(p, dpi=120, bbox_inches="tight")
        paths.append(p)
    plt.close(fig)
    return paths


def _scenario(cases, name, **sets):
    s = load(os.path.join(cases, name + ".toml"))
    for k, v in sets.items():
        s.set(k.replace("__", "."), v)
    return s


# ---------------------------------------------------------------- Fig. 3


def fig3(cases, out_dir):
    """Actual (eq. 5) and ideal (eq. 4) Q_c and P_c over U_c and theta_v under LVRT."""
    a = _scenario(cases, "fig3").analyze(surface=True)
    s = a["surface"]
    u, th = np.unique(s["u_pu"]), np.unique(s["theta_v_deg"])
    shape = (len(u), len(th))
    U, T = s["u_pu"].reshape(shape), s["theta_v_deg"].reshape(shape)
    fig = plt.figure(figsize=(12, 5))
    for k, (key, title) in enumerate((("q", "(a) reactive power Q_c"), ("p", "(b) active power P_c"))):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        ax.plot_surface(U, T, s["%s_actual_pu" % key].reshape(shape), color="tab:blue", alpha=0.7,
                        linewidth=0)
        ax.plot_surface(U, T, s["%s_ideal_pu" % key].reshape(shape), color="tab:orange", alpha=0.6,
                        linewidth=0)
        ax.set_xlabel("U_c (pu)")
        ax.set_ylabel("theta_v (deg)")
        ax.set_zlabel("%s_c (pu, system base)" % key.upper())
        ax.set_title(title)
    fig.suptitle("Fig. 3: power injection under LVRT, actual (eq. 5, blue) vs ideal (eq. 4, orange); "
                 "I_max = 1.2, U_low = 0.9, K_q = 2")
    return _save(fig, out_dir, "fig3")


# ---------------------------------------------------------------- Figs. 6-8


def _c(z):
    return complex(z[0], z[1])


def _phase(ax, pd, title, paper_note):
    ug, uc0, icz0 = _c(pd["u_g_th_pu"]), _c(pd["pre_fault"]["u_c_pu"]), _c(pd["pre_fault"]["i_c_z_eq_pu"])
    uc, icz, ic = _c(pd["post_fault"]["u_c_pu"]), _c(pd["post_fault"]["i_c_z_eq_pu"]), _c(pd["post_fault"]["i_c_pu"])
    r_ref = pd["reference_circle"]["radius_pu"]
    r_i = pd["current_circle"]["radius_pu"]
    t = np.linspace(0, 2 * math.pi, 361)
    ax.plot(r_ref * np.cos(t), r_ref * np.sin(t), "--", color="purple", lw=1, label="|U_c| = U_ref")
    ax.plot(ug.real + r_i * np.cos(t), ug.imag + r_i * np.sin(t), "--", color="tab:blue", lw=1,
            label="|I_c Z_eq| around U'_g")
    hv = pd["higher_voltage_directions_deg"]
    if isinstance(hv, list):
        a0, a1 = math.radians(hv[0]), math.radians(hv[1])
        if a1 < a0:
            a1 += 2 * math.pi
        arc = np.linspace(a0, a1, 200)
        xs = np.concatenate(([ug.real], ug.real + r_i * np.cos(arc)))
        ys = np.concatenate(([ug.imag], ug.imag + r_i * np.sin(arc)))
        ax.fill(xs, ys, color="tab:blue", alpha=0.15, label="I_c Z_eq giving |U_c| > U_ref")
    ud = pd["u_c_directions_deg"]
    if isinstance(ud, list):
        rr = 1.6 * max(abs(ug), r_ref)
        a0, a1 = math.radians(ud[0]), math.radians(ud[1])
        if a1 < a0:
            a1 += 2 * math.pi
        arc = np.linspace(a0, a1, 100)
        ax.fill(np.concatenate(([0], rr * np.cos(arc))), np.concatenate(([0], rr * np.sin(arc))),
                color="purple", alpha=0.08, label="directions U_c can take")

    def arrow(z0, z, color, style="-", label=None):
        ax.annotate("", xy=(z.real, z.imag), xytext=(z0.real, z0.imag),
                    arrowprops=dict(arrowstyle="->", color=color, linestyle=style, lw=1.6))
        if label:
            ax.plot([], [], style, color=color, label=label)

    arrow(0, ug, "black", label="U'_g")
    arrow(0, uc0, "purple", "--", label="pre-fault U_c")
    arrow(ug, ug + icz0, "tab:blue", "--", label="pre-fault I_c Z_eq")
    arrow(0, uc, "purple", label="post-fault U_c")
    arrow(ug, ug + icz, "tab:blue", label="post-fault I_c Z_eq")
    arrow(0, ic * 0.5, "tab:green", label="post-fault I_c (x0.5)")
    ax.set_aspect("equal")
    ax.axhline(0, color="grey", lw=0.5)
    ax.axvline(0, color="grey", lw=0.5)
    ax.set_xlabel("Re (pu)")
    ax.set_ylabel("Im (pu)")
    ax.set_title(title + "\n" + paper_note, fontsize=9)
    ax.legend(fontsize=7, loc="lower left")


def _phase_fig(cases, out_dir, name, case, delta, title, note):
    a = _scenario(cases, case).analyze(phase_diagram=True, phase_delta_deg=delta)
    fig, ax = plt.subplots(figsize=(7, 7))
    crit = ", ".join("%.2f" % c for c in a["critical_delta_deg"])
    _phase(ax, a["phase_diagram"], title, note + "; ibrsim critical angles: " + crit + " deg")
    return _save(fig, out_dir, name)


def fig6(cases, out_dir):
    return _phase_fig(cases, out_dir, "fig6", "fig6", 130.0,
                      "Fig. 6: after clearance of a remote fault (delta_c = 130 deg)",
                      "paper: U'_g = 0.9214 - j0.3544, Z_eq = 0.0644 + j0.3675")


def fig7(cases, out_dir):
    return _phase_fig(cases, out_dir, "fig7", "fig7", -80.0,
                      "Fig. 7: after clearance of a nearby fault (delta_c = -80 deg)",
                      "paper: K_q = 2, Z_c = 0.0684 + j0.1879")


def fig8(cases, out_dir):
    return _phase_fig(cases, out_dir, "fig8", "fig8", -156.01,
                      "Fig. 8: after clearance with IM load (delta_c = delta_c,cr)",
                      "paper: delta_c,cr = -156.01 deg (eq. 7)")


# ---------------------------------------------------------------- Fig. 12


def fig12(cases, out_dir):
    """Stability domains of both strategies, reverse boundaries over the grid classification."""
    fig, ax = plt.subplots(figsize=(9, 6))
    text = []
    for st, style in (("traditional", TRAD), ("decoupled", DEC)):
        d = _scenario(cases, "fig12", converter__gfl__lvrt__strategy=st).domain(method="both", grid_points=121)
        g = d["grid"]
        inside = g["stable"] > 0.5
        ax.scatter(g["delta_deg"][inside], g["omega_rad_s"][inside], s=2, color=style["color"], alpha=0.15)
        b = d["boundary"]
        for k in np.unique(b["branch"]):
            sel = b["branch"] == k
            x, y = b["delta_deg"][sel], b["omega_rad_s"][sel]
            # A branch that leaves the window and comes back: do not join across the gap.
            gap = np.hypot(np.diff(x), np.diff(y)) > 5.0
            x, y = np.insert(x, np.nonzero(gap)[0] + 1, np.nan), np.insert(y, np.nonzero(gap)[0] + 1, np.nan)
            ax.plot(x, y, color=style["color"], lw=2,
                    label=style["label"] if k == np.unique(b["branch"])[0] else None)
        for e in d["equilibria"]["unstable"]:
            ax.plot(e["delta_deg"], 0, "x", color=style["color"], markersize=9)
        text.append("%s: area %.3f (reverse) / %.3f (grid)" % (st, d["area_fraction"]["reverse"],
                                                                 d["area_fraction"]["grid"]))
    for e in d["equilibria"]["stable"]:
        ax.plot(e["delta_deg"], 0, "o", color="black", label="stable equilibrium")
    ax.set_xlabel("delta_c (deg)")
    ax.set_ylabel("omega_c (rad/s)")
    ax.set_title("Fig. 12: post-fault stability domains (Fig. 6 circuit, K_p = 20, K_i = 200)\n"
                 + "; ".join(text), fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, out_dir, "fig12")


# ---------------------------------------------------------------- Figs. 13-15


def _time_fig(title, runs, name, out_dir, marks=None, fault=None):
    """runs: [(result, style)]; marks: [(column, value, label)] horizontal reference lines."""
    rows = [("delta_deg", "delta_c (deg)"), ("u_pu", "U_c (pu)"), ("p_mw", "P_c (MW)"),
            ("q_mvar", "Q_c (MVAr)")]
    fig, axes = plt.subplots(len(rows), 1, figsize=(9, 2.3 * len(rows)), sharex=True)
    for r, style in runs:
        t = r["t_s"]
        for ax, (col, label) in zip(axes, rows):
            ax.plot(t, r[col], color=style["color"], label=style["label"], lw=style.get("lw", 1.4),
                    ls=style.get("ls", "-"))
            ax.set_ylabel(label)
    for ax in axes:
        ax.grid(alpha=0.3)
        if fault:
            ax.axvspan(fault[0], fault[1], color="grey", alpha=0.12)
    if marks:
        for (col, value, label) in marks:
            ax = axes[[c for c, _ in rows].index(col)]
            ax.axhline(value, color="black", lw=0.8, ls=":")
            ax.annotate(label, xy=(ax.get_xlim()[1], value), fontsize=7, ha="right", va="bottom")
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(title, fontsize=10)
    return _save(fig, out_dir, name)


def fig13(cases, out_dir):
    """Case 1: impedance load, nearby fault, 0.15 s."""
    runs = []
    for st, style in (("traditional", TRAD), ("decoupled", DEC)):
        s = _scenario(cases, "case1", converter__gfl__lvrt__strategy=st)
        runs.append((s.simulate(), style))
        emt = dict(style, label=style["label"] + " (EMT)", ls="--", lw=1.0)
        runs.append((s.simulate(engine="emt"), emt))
    marks = [("u_pu", 1.246, "paper: max 1.246 pu (traditional)"),
             ("u_pu", 1.182, "paper: max 1.182 pu (decoupled)"),
             ("q_mvar", 82.24, "paper: max 82.24 MVAr (traditional)"),
             ("q_mvar", 46.34, "paper: max 46.34 MVAr (decoupled)")]
    return _time_fig("Fig. 13: Case 1 (impedance load, nearby fault, 0.15 s), RMS (solid) and EMT "
                     "(dashed, one-cycle meters)", runs, "fig13",
                     out_dir, marks=marks, fault=(0.1, 0.25))


def fig14(cases, out_dir):
    """Case 2 at the traditional law's CCT, with the Fig. 12 reading K_p = 20."""
    base = _scenario(cases, "case2", converter__gfl__pll__kp=20.0)
    cct = base.cct(tol_s=1e-3)["cct_s"]
    d = cct if cct is not None else 0.144
    runs = []
    for st, style in (("traditional", TRAD), ("decoupled", DEC)):
        s = _scenario(cases, "case2", converter__gfl__pll__kp=20.0, converter__gfl__lvrt__strategy=st,
                      fault__f1__duration_s=d, simulation__t_end_s=1.0)
        runs.append((s.simulate(), style))
    return _time_fig("Fig. 14: Case 2 (impedance load, remote fault), K_p = 20, at the traditional "
                     "CCT %.4f s (paper: 0.144 s)" % d, runs, "fig14", out_dir, fault=(0.1, 0.1 + d))


def _lvrt_curve_gbt(t_since):
    t = np.asarray(t_since)
    return np.where(t < 0.625, 0.2, np.minimum(0.9, 0.2 + (0.9 - 0.2) * (t - 0.625) / (2.0 - 0.625)))


def fig15(cases, out_dir):
    """Case 3: IM load, nearby fault; 0.180 s traditional, 0.224 s decoupled; LVRT curve; U_dc."""
    runs = []
    for st, dur, style in (("traditional", 0.180, TRAD), ("decoupled", 0.224, DEC)):
        s = _scenario(cases, "case3", converter__gfl__lvrt__strategy=st, fault__f1__duration_s=dur)
        runs.append((s.simulate(), style))
    rows = [("delta_deg", "delta_c (deg)"), ("u_pu", "U_c (pu)"), ("p_mw", "P_c (MW)"),
            ("q_mvar", "Q_c (MVAr)"), ("u_dc_pu", "U_dc (pu)")]
    fig, axes = plt.subplots(len(rows), 1, figsize=(9, 2.3 * len(rows)), sharex=True)
    for r, style in runs:
        for ax, (col, label) in zip(axes, rows):
            ax.plot(r["t_s"], r[col], color=style["color"], label=style["label"], lw=1.4)
            ax.set_ylabel(label)
    t = np.linspace(0.1, 3.0, 400)
    axes[1].plot(t, _lvrt_curve_gbt(t - 0.1), "k--", lw=1, label="GB/T 19963.1 LVRT curve")
    for value, label in ((100 / U_BASE_KV, "paper: ~100 kV, traditional"),
                         (166 / U_BASE_KV, "paper: ~166 kV, decoupled")):
        axes[1].axhline(value, color="black", lw=0.8, ls=":")
        axes[1].annotate(label, xy=(1.0, value), fontsize=7, ha="left", va="bottom")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.axvspan(0.1, 0.324, color="grey", alpha=0.1)
    axes[0].legend(fontsize=8)
    axes[1].legend(fontsize=7, loc="lower right")
    axes[-1].set_xlabel("t (s)")
    fig.suptitle("Fig. 15: Case 3 (IM load, nearby fault through 10 ohm); fault 0.180 s traditional, "
                 "0.224 s decoupled", fontsize=10)
    return _save(fig, out_dir, "fig15")


def fig17(cases, out_dir):
    """Cases 4 and 5 (the modified IEEE 9-bus system): U_c under both laws, RMS and EMT."""
    fig, axes = plt.subplots(2, 1, figsize=(9, 6.5))
    for ax, (case, title, marks) in zip(axes, (
            ("case4", "(a) Case 4: remote fault (Z_7 = 0.03 + j0.3 pu), 50 % motor load",
             [(0.674, "paper: 155 kV (0.674 pu), traditional"), (0.848, "paper: 195 kV (0.848 pu), decoupled")]),
            ("case5", "(b) Case 5: nearby fault (Z_7 = 0.05 + j0.07 pu), impedance load",
             [(1.530, "paper: 352 kV (1.530 pu), traditional"), (1.222, "paper: 281 kV (1.222 pu), decoupled")]))):
        for st, style in (("traditional", TRAD), ("decoupled", DEC)):
            s = _scenario(cases, case, converter__gfl__lvrt__strategy=st, simulation__t_end_s=1.0)
            r = s.simulate()
            ax.plot(r["t_s"], np.asarray(r["u_pu"]) * U_BASE_KV, color=style["color"], label=style["label"], lw=1.4)
            e = s.simulate(engine="emt")
            ax.plot(e["t_s"], np.asarray(e["u_pu"]) * U_BASE_KV, color=style["color"], ls="--", lw=1.0,
                    label=style["label"] + " (EMT)")
        for value, label in marks:
            ax.axhline(value * U_BASE_KV, color="black", lw=0.8, ls=":")
            ax.annotate(label, xy=(0.55, value * U_BASE_KV), fontsize=7, ha="left", va="bottom")
        ax.axvspan(0.1, 0.2, color="grey", alpha=0.1)
        ax.set_title(title, fontsize=9)
        ax.set_ylabel("U_c (kV)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    axes[-1].set_xlabel("t (s)")
    fig.suptitle("Fig. 17: modified IEEE 9-bus system, converter voltage (RMS solid, EMT dashed); "
                 "Z_7 on the converter's base (docs/MODEL.md §15)", fontsize=10)
    fig.tight_layout()
    return _save(fig, out_dir, "fig17")


def unbalanced_case1_slg(cases, out_dir):
    """Case 1's circuit, a-g fault at the load bus (cases/examples/case1_slg.toml), the converter
    with the VDE-AR-N 4120 negative-sequence law: the PCC's phase voltages (EMT), its sequence
    voltages and the converter's sequence currents, RMS (solid) over EMT (dashed)."""
    examples = os.path.join(os.path.dirname(os.path.abspath(cases)), "examples")
    s = load(os.path.join(examples, "case1_slg.toml"))
    s.set("converter.gfl.lvrt.negative_sequence", "vde4120")
    s.set("simulation.t_end_s", 0.4)
    r = s.simulate()
    e = s.simulate(engine="emt", waveforms=True)
    w = e.waveforms
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    ax = axes[0]
    for ph, color in (("a", "tab:blue"), ("b", "tab:orange"), ("c", "tab:green")):
        ax.plot(w["t_s"], w["v_%s_pu" % ph], color=color, lw=0.7, label="v_%s (EMT)" % ph)
    ax.set_ylabel("PCC phase voltage (pu)")
    ax.set_title("(a) PCC phase voltages (EMT)", fontsize=9)
    ax.legend(fontsize=7, loc="lower right", ncol=3)
    ax = axes[1]
    for ch, color, label in (("gfl.u1_pu", "tab:blue", "U1"), ("gfl.u2_pu", "tab:red", "U2"),
                             ("gfl.u0_pu", "tab:grey", "U0")):
        ax.plot(r["t_s"], r[ch], color=color, lw=1.4, label=label + " RMS")
        ax.plot(e["t_s"], e[ch], color=color, lw=1.0, ls="--", label=label + " EMT")
    ax.set_ylabel("sequence voltage (pu)")
    ax.set_title("(b) PCC sequence voltages", fontsize=9)
    ax.legend(fontsize=7, loc="center right", ncol=3)
    ax = axes[2]
    for ch, color, label in (("gfl.i1_pu", "tab:blue", "I1"), ("gfl.i2_pu", "tab:red", "I2"),
                             ("gfl.i_peak_pu", "black", "largest phase")):
        ax.plot(r["t_s"], r[ch], color=color, lw=1.4, label=label + " RMS")
        ax.plot(e["t_s"], e[ch], color=color, lw=1.0, ls="--", label=label + " EMT")
    ax.set_ylabel("converter current (pu, S_c)")
    ax.set_xlabel("t (s)")
    ax.set_title("(c) converter sequence currents (I2 = k2·U2 leading by 90°, the largest phase "
                 "held at I_max)", fontsize=9)
    ax.legend(fontsize=7, loc="center right", ncol=3)
    for a in axes:
        a.axvspan(0.1, 0.25, color="grey", alpha=0.1)
        a.grid(alpha=0.3)
    fig.suptitle("Case 1 circuit, a-g fault at the load bus, negative-sequence law vde4120 "
                 "(k2 = K_q): RMS solid, EMT dashed (docs/MODEL.md §16)", fontsize=10)
    fig.tight_layout()
    return _save(fig, out_dir, "unbalanced_case1_slg")


# ---------------------------------------------------------------- sweeps (issue #13)


def _tick(a):
    return "%.3g" % a if isinstance(a, float) else str(a)


def _heat_maps(cases, out_dir, sweep, name, x_key, y_key, value, title, label, y_labels=None):
    """Both LVRT laws side by side: `value` over (x_key, y_key) from a sweep in cases/studies."""
    from . import sweep as run_sweep

    studies = os.path.join(os.path.dirname(cases), "studies")
    t = run_sweep(os.path.join(studies, sweep), out=os.path.join(out_dir, name + "-sweep"))
    get = (lambda k: np.asarray(t[k])) if isinstance(t, dict) else (lambda k: t[k].to_numpy())
    strategy, x, y, v = get("converter.gfl.lvrt.strategy"), get(x_key), get(y_key), get(value)
    v = np.asarray(v, dtype=float)
    xs = sorted(set(x.tolist()))
    ys = list(dict.fromkeys(y.tolist()))
    finite = v[np.isfinite(v)]
    vmin, vmax = (finite.min(), finite.max()) if finite.size else (0.0, 1.0)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), sharey=True)
    for ax, st in zip(axes, ("traditional", "decoupled")):
        grid = np.full((len(ys), len(xs)), np.nan)
        for xi, yi, vi, si in zip(x, y, v, strategy):
            if si == st:
                grid[ys.index(yi), xs.index(xi)] = vi
        im = ax.imshow(grid, origin="lower", aspect="auto", vmin=vmin, vmax=vmax, cmap="viridis")
        for (r, c), val in np.ndenumerate(grid):
            ax.text(c, r, "-" if np.isnan(val) else "%.3g" % val, ha="center", va="center",
                    fontsize=7, color="white")
        ax.set_xticks(range(len(xs)), [_tick(a) for a in xs])
        ax.set_yticks(range(len(ys)), y_labels or [_tick(a) for a in ys])
        ax.set_xlabel(x_key)
        ax.set_title("%s LVRT" % st)
    axes[0].set_ylabel(y_key)
    fig.colorbar(im, ax=axes, label=label)
    fig.suptitle(title, fontsize=10)
    return _save(fig, out_dir, name)


def sweep_case2_cct(cases, out_dir):
    """Case 2's CCT over the PLL gains (cases/studies/case2_cct_pll.toml)."""
    return _heat_maps(cases, out_dir, "case2_cct_pll.toml", "sweep_case2_cct",
                      "converter.gfl.pll.kp", "converter.gfl.pll.ki", "cct_s",
                      "Case 2: critical clearing time (s) over K_p and K_i (RMS, synchronism)",
                      "CCT (s)")


def sweep_case1_peak(cases, out_dir):
    """Case 1's peak post-fault voltage over X_c and K_q (cases/studies/case1_peak_voltage.toml)."""
    return _heat_maps(cases, out_dir, "case1_peak_voltage.toml", "sweep_case1_peak",
                      "converter.gfl.lvrt.k_q", "branch.zc.z_pu", "max_voltage_pu_post",
                      "Case 1: max U_c after clearing (pu) over K_q and Z_c (RMS)",
                      "max U_c post (pu)")


# ---------------------------------------------------------------- small-signal (issue #27)

_DC_LINK = {"u_dc_kv": 640.0, "c_uf": 100.0, "kp": 2.0, "ki": 20.0}  # Case 3's


def _case1_scr(z_c):
    """The SCR at Case 1's PCC with the converter branch Z_c (system pu): (S_b/S_c)/|Z_th|,
    Z_th = Z_c + Z_g ∥ Z_l (cases/studies/case1_smallsignal_pll_scr.toml)."""
    zg, zl = 0.1j, 0.495 + 0.0495j
    return (100.0 / 120.0) / abs(z_c + zg * zl / (zg + zl))


def _pll_bandwidth_hz(kp, ki):
    """The -3 dB bandwidth of the PLL's closed loop (K_p·s + K_i)/(s² + K_p·s + K_i) at
    u_gd = 1 pu: ω_n·√(1 + 2ζ² + √((1 + 2ζ²)² + 1)), ω_n = √K_i, ζ = K_p/(2√K_i)."""
    wn, zeta = math.sqrt(ki), kp / (2.0 * math.sqrt(ki))
    a = 1.0 + 2.0 * zeta * zeta
    return wn * math.sqrt(a + math.sqrt(a * a + 1.0)) / (2.0 * math.pi)


def _eigenvalues(s, limit=200.0):
    d = s.smallsignal(modes=0)
    return [complex(e["re"], e["im"]) for e in d["eigenvalues"] if abs(complex(e["re"], e["im"])) < limit]


def smallsignal_root_locus(cases, out_dir):
    """Case 1's eigenvalues (|λ| < 200/s) over the PLL gain K_p (Table II's K_i), and over the SCR
    with Case 3's DC link, where a real eigenvalue crosses into the right half-plane."""
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 5))
    kps = np.geomspace(2.0, 200.0, 41)
    cmap = plt.get_cmap("viridis")
    for i, kp in enumerate(kps):
        lam = _eigenvalues(_scenario(cases, "case1", converter__gfl__pll__kp=float(kp)))
        a1.scatter([z.real for z in lam], [z.imag for z in lam], s=9,
                   color=cmap(i / (len(kps) - 1)))
    lam = _eigenvalues(_scenario(cases, "case1"))
    a1.scatter([z.real for z in lam], [z.imag for z in lam], s=50, facecolors="none",
               edgecolors="red", label="Table II: K_p = 20")
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=matplotlib.colors.LogNorm(kps[0], kps[-1]))
    fig.colorbar(sm, ax=a1, label="K_p (rad/s per pu)")
    a1.axvline(0.0, color="grey", lw=0.8)
    a1.set_xlabel("Re λ (1/s)")
    a1.set_ylabel("Im λ (rad/s)")
    a1.set_title("Case 1: root locus over the PLL's K_p (K_i = 1000)")
    a1.legend(loc="upper left", fontsize=8)
    ks = np.concatenate([np.linspace(0.1, 0.75, 14), np.linspace(0.76, 0.84, 17)])
    scrs = [_case1_scr(k * (1 + 1j)) for k in ks]
    norm = matplotlib.colors.Normalize(min(scrs), max(scrs))
    for k, r in zip(ks, scrs):
        s = _scenario(cases, "case1")
        s.set("branch.zc.z_pu", [float(k), float(k)])
        s.set("converter.gfl.dc_link", _DC_LINK)
        lam = _eigenvalues(s, limit=60.0)
        a2.scatter([z.real for z in lam], [z.imag for z in lam], s=9, color=cmap(norm(r)))
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=norm)
    fig.colorbar(sm, ax=a2, label="SCR at the PCC")
    a2.axvline(0.0, color="grey", lw=0.8)
    a2.set_xlabel("Re λ (1/s)")
    a2.set_ylabel("Im λ (rad/s)")
    a2.set_title("Case 1 with a DC link: root locus over the SCR (Z_c = k(1+j); |λ| < 60/s)\n"
                 "the DC loop's pair meets the real axis, a root crosses at SCR 0.677",
                 fontsize=9)
    return _save(fig, out_dir, "smallsignal_root_locus")


def smallsignal_scr_map(cases, out_dir):
    """Case 1's least damping ratio over the SCR and the PLL's gain and bandwidth
    (cases/studies/case1_smallsignal_pll_scr.toml)."""
    from . import sweep as run_sweep

    studies = os.path.join(os.path.dirname(cases), "studies")
    name = "smallsignal_scr_map"
    t = run_sweep(os.path.join(studies, "case1_smallsignal_pll_scr.toml"),
                  out=os.path.join(out_dir, name + "-sweep"))
    get = (lambda k: list(t[k])) if isinstance(t, dict) else (lambda k: t[k].tolist())
    kp, zc, zeta, stable = (get(k) for k in ("converter.gfl.pll.kp", "branch.zc.z_pu",
                                               "least_damping_ratio", "stable"))
    scr = []
    for z in zc:
        re, im = (float(v) for v in str(z).strip("[]").split(","))
        scr.append(round(_case1_scr(complex(re, im)), 3))
    kps = sorted(set(kp))
    scrs = sorted(set(scr))
    grid = np.full((len(scrs), len(kps)), np.nan)
    text = {}
    for k, r, zt, st in zip(kp, scr, zeta, stable):
        i, j = scrs.index(r), kps.index(k)
        grid[i, j] = zt
        text[(i, j)] = ("%.3f" % zt) if st in ("true", "false") else "no steady\nstate"
        if st == "false":
            text[(i, j)] += "\nunstable"
    fig, ax = plt.subplots(figsize=(8, 6.5))
    im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis", vmin=0.0)
    for (i, j), s in text.items():
        ax.text(j, i, s, ha="center", va="center", fontsize=7,
                color="white" if np.isfinite(grid[i, j]) and grid[i, j] < 0.6 else "black")
    ax.set_xticks(range(len(kps)),
                  ["%.3g\n(%.1f Hz)" % (k, _pll_bandwidth_hz(k, 1000.0)) for k in kps])
    ax.set_yticks(range(len(scrs)), ["%.3g" % r for r in scrs])
    ax.set_xlabel("PLL K_p (rad/s per pu), K_i = 1000; the PLL's bandwidth at u_gd = 1 pu")
    ax.set_ylabel("SCR at the PCC (Z_c = k(1+j))")
    fig.colorbar(im, ax=ax, label="least damping ratio ζ")
    fig.text(0.01, -0.02, "Every point with a steady state is stable: the PLL pair's Re λ ≈ −K_p·u_gd/2 "
             "reaches 0 only with u_gd, where the steady state ends;\nat SCR 0.6 the PCC voltage "
             "is below U_low = 0.9 pu and the steady state is in LVRT (its own modes).",
             fontsize=7)
    ax.set_title("Case 1: small-signal stability over the SCR and the PLL bandwidth (pre-fault)",
                 fontsize=10)
    return _save(fig, out_dir, name)


FIGURES = {
    "fig3": fig3,
    "fig6": fig6,
    "fig7": fig7,
    "fig8": fig8,
    "fig12": fig12,
    "fig13": fig13,
    "fig14": fig14,
    "fig15": fig15,
    "fig17": fig17,
    "unbalanced_case1_slg": unbalanced_case1_slg,
    "sweep_case2_cct": sweep_case2_cct,
    "sweep_case1_peak": sweep_case1_peak,
    "smallsignal_root_locus": smallsignal_root_locus,
    "smallsignal_scr_map": smallsignal_scr_map,
}


def main(argv=None):
    p = argparse.ArgumentParser(prog="python3 -m ibrsim.figures", description=__doc__.splitlines()[0])
    p.add_argument("out_dir")
    p.add_argument("--only", nargs="*", choices=sorted(FIGURES), help="only these figures")
    p.add_argument("--cases", help="the cases/paper folder (default: found from the package)")
    a = p.parse_args(argv)
    cases = a.cases or _cases_dir()
    for name in a.only or FIGURES:
        paths = FIGURES[name](cases, a.out_dir)
        print("wrote " + ", ".join(paths))
    return 0


if __name__ == "__main__":
    sys.exit(main())
