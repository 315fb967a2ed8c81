"""The COMTRADE record of an EMT run, read back by an independent reader (this file's), matches
the waveforms CSV of the same run."""
import csv
import math
import os
import subprocess

from conftest import BINARY, case


def read_comtrade(stem):
    """A minimal IEEE C37.111-1999 ASCII reader: returns (cfg dict, time in s, {id: values})."""
    with open(stem + ".cfg", newline="") as f:
        lines = [l.rstrip("\r\n") for l in f]
    station, device, rev = lines[0].split(",")
    assert rev == "1999"
    total, na, nd = lines[1].split(",")
    na, nd = int(na[:-1]), int(nd[:-1])
    assert int(total) == na + nd
    analog = []
    for l in lines[2:2 + na]:
        p = l.split(",")
        assert len(p) == 13, l
        analog.append({"id": p[1], "phase": p[2], "unit": p[4], "a": float(p[5]), "b": float(p[6]),
                       "min": int(p[8]), "max": int(p[9])})
    k = 2 + na + nd
    freq = float(lines[k])
    nrates = int(lines[k + 1])
    assert nrates == 1
    rate, endsamp = lines[k + 2].split(",")
    rate, endsamp = float(rate), int(endsamp)
    assert lines[k + 5] == "ASCII"
    timemult = float(lines[k + 6])
    t, values = [], {a["id"]: [] for a in analog}
    with open(stem + ".dat", newline="") as f:
        for n, l in enumerate(f):
            p = l.rstrip("\r\n").split(",")
            assert int(p[0]) == n + 1
            t.append(int(p[1]) * timemult * 1e-6)
            for a, raw in zip(analog, p[2:2 + na]):
                x = int(raw)
                assert a["min"] <= x <= a["max"]
                values[a["id"]].append(a["a"] * x + a["b"])
    assert len(t) == endsamp
    return {"station": station, "freq": freq, "rate": rate, "analog": analog}, t, values


def test_comtrade_matches_the_waveforms_csv(tmp_path):
    out = str(tmp_path / "ct")
    p = subprocess.run([BINARY, "simulate", case("case1"), "--engine", "emt", "--comtrade", "--waveforms",
                        "--out", out, "--set", "simulation.t_end_s=0.3"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    cfg, t, values = read_comtrade(os.path.join(out, "case1"))
    assert cfg["freq"] == 60 and abs(cfg["rate"] - 50000) < 1e-6
    assert [a["id"] for a in cfg["analog"]] == ["PCC Va", "PCC Vb", "PCC Vc", "PCC Ia", "PCC Ib", "PCC Ic"]
    u_peak = 230 * math.sqrt(2 / 3)
    i_peak = 100 / (math.sqrt(3) * 230) * math.sqrt(2)
    with open(os.path.join(out, "waveforms.csv")) as f:
        rows = [[float(x) for x in r] for r in list(csv.reader(f))[1:]]
    by_time = {round(r[0], 9): r for r in rows}
    checked = 0
    for k, tk in enumerate(t):
        r = by_time.get(round(tk, 9))
        if r is None:
            continue
        for c, (cid, base) in enumerate((("PCC Va", u_peak), ("PCC Vb", u_peak), ("PCC Vc", u_peak),
                                         ("PCC Ia", i_peak), ("PCC Ib", i_peak), ("PCC Ic", i_peak))):
            a = cfg["analog"][c]["a"]
            assert abs(values[cid][k] - r[1 + c] * base) <= a * 0.51 + 1e-12, (tk, cid)
        checked += 1
    assert checked > 0.99 * len(t)
    # A bolted fault at the load bus: the PCC voltage collapses from about 1.09 pu.
    assert max(abs(v) for v in values["PCC Va"][:5000]) > 0.9 * 1.09 * u_peak
