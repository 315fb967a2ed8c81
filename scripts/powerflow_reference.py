#!/usr/bin/env python3
"""An AC power flow written independently of ibrsim, as its reference (tests/python/test_powerflow.py,
scripts/validate.py).

It shares no code with ibrsim: its own reader of MATPOWER case files (the numeric matrices of
version 2), its own admittance matrix (scipy.sparse) and another formulation — Newton–Raphson in
rectangular coordinates (e, f) with |V|² equations at PV buses, solved with scipy's SuperLU.
Q limits are not enforced.

Usage: powerflow_reference.py CASE.m   (prints bus, Vm, Va)
"""
import re
import sys

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


def read_case(path):
    """The numeric matrices of a MATPOWER v2 file: {name: 2-D array}, plus baseMVA."""
    text = open(path).read()
    text = re.sub(r"%[^\n]*", "", text)
    out = {"baseMVA": float(re.search(r"mpc\.baseMVA\s*=\s*([0-9.eE+-]+)", text).group(1))}
    for name in ("bus", "gen", "branch"):
        body = re.search(r"mpc\." + name + r"\s*=\s*\[(.*?)\]", text, re.S).group(1)
        rows = [r.split() for r in re.split(r"[;\n]", body) if r.strip()]
        out[name] = np.array([[float(v.replace("Inf", "inf")) for v in r] for r in rows])
    return out


def reference_power_flow(mpc, tol=1e-11, max_it=30):
    bus, gen, branch, base = mpc["bus"], mpc["gen"], mpc["branch"], mpc["baseMVA"]
    n = len(bus)
    idx = {int(b): i for i, b in enumerate(bus[:, 0])}
    # Admittance matrix from the pi sections with a complex tap at the from end.
    on = branch[:, 10] > 0
    f = np.array([idx[int(b)] for b in branch[on, 0]])
    t = np.array([idx[int(b)] for b in branch[on, 1]])
    ys = 1.0 / (branch[on, 2] + 1j * branch[on, 3])
    ratio = np.where(branch[on, 8] == 0.0, 1.0, branch[on, 8])
    tap = ratio * np.exp(1j * np.radians(branch[on, 9]))
    half_b = 0.5j * branch[on, 4]
    rows = np.concatenate([f, f, t, t, np.arange(n)])
    cols = np.concatenate([f, t, f, t, np.arange(n)])
    vals = np.concatenate([(ys + half_b) / np.abs(tap) ** 2, -ys / np.conj(tap), -ys / tap,
                           ys + half_b, (bus[:, 4] + 1j * bus[:, 5]) / base])
    Y = sp.csr_matrix((vals, (rows, cols)), shape=(n, n))
    # Specified injections and bus roles.
    gen_on = gen[gen[:, 7] > 0]
    gbus = np.array([idx[int(b)] for b in gen_on[:, 0]])
    s_spec = -(bus[:, 2] + 1j * bus[:, 3]) / base
    np.add.at(s_spec, gbus, (gen_on[:, 1] + 1j * gen_on[:, 2]) / base)
    kind = bus[:, 1].astype(int)
    has_gen = np.zeros(n, bool)
    has_gen[gbus] = True
    kind[(kind == 2) & ~has_gen] = 1
    v_set = bus[:, 7].copy()
    for g, b in zip(gen_on, gbus):
        if kind[b] in (2, 3):
            v_set[b] = g[5]
    v = v_set * np.exp(1j * np.radians(bus[:, 8]))
    slack = kind == 3
    pq, pv = np.where(kind == 1)[0], np.where(kind == 2)[0]
    free = np.where(~slack)[0]  # e and f unknown at every non-slack bus
    for it in range(max_it + 1):
        i_bus = Y @ v
        s = v * np.conj(i_bus)
        mis = np.concatenate([(s - s_spec).real[pq], (s - s_spec).imag[pq],
                              (s - s_spec).real[pv], (np.abs(v) ** 2 - v_set ** 2)[pv]])
        if np.max(np.abs(mis)) < tol:
            break
        # dS/de = diag(V) conj(Y) + diag(conj(I)); dS/df = -j diag(V) conj(Y) + j diag(conj(I)).
        dV = sp.diags(v)
        dI = sp.diags(np.conj(i_bus))
        dS_de = (dV @ np.conj(Y) + dI).tocsr()
        dS_df = (-1j * (dV @ np.conj(Y)) + 1j * dI).tocsr()
        e2 = sp.diags(2.0 * v.real).tocsr()
        f2 = sp.diags(2.0 * v.imag).tocsr()
        J = sp.vstack([
            sp.hstack([dS_de[pq][:, free].real, dS_df[pq][:, free].real]),
            sp.hstack([dS_de[pq][:, free].imag, dS_df[pq][:, free].imag]),
            sp.hstack([dS_de[pv][:, free].real, dS_df[pv][:, free].real]),
            sp.hstack([e2[pv][:, free], f2[pv][:, free]]),
        ]).tocsc()
        dx = spla.spsolve(J, -mis)
        v[free] += dx[:len(free)] + 1j * dx[len(free):]
    else:
        raise AssertionError("the reference did not converge")
    return np.abs(v), np.degrees(np.angle(v)), it


if __name__ == "__main__":
    vm, va, iterations = reference_power_flow(read_case(sys.argv[1]))
    ids = read_case(sys.argv[1])["bus"][:, 0]
    print("converged in %d iterations" % iterations)
    for i, m, a in zip(ids, vm, va):
        print("%7d %.9f %.9f" % (i, m, a))
