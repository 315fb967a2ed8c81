"""ibrsim.sweep: the table of `ibrsim sweep` as a pandas DataFrame, or numpy arrays without
pandas; the same numbers as the scenario's own study at each point."""
import math
import sys

import pytest

import ibrsim
from conftest import case


def sweep_file(tmp_path, body, scenario="case1"):
    p = tmp_path / "s.toml"
    p.write_text(f'scenario = "{case(scenario)}"\n' + body)
    return p


BODY = """study = "cct"
[options]
tol_s = 1e-3
[axes]
"converter.gfl.pll.kp" = [10.0, 20.0]
"converter.gfl.pll.ki" = [200.0, -1.0]
"""


def test_a_sweep_is_a_dataframe_with_a_row_per_point(tmp_path):
    pandas = pytest.importorskip("pandas")
    t = ibrsim.sweep(sweep_file(tmp_path, BODY, "case2"), out=tmp_path / "out", threads=2)
    assert isinstance(t, pandas.DataFrame)
    assert list(t.columns[:3]) == ["point", "converter.gfl.pll.kp", "converter.gfl.pll.ki"]
    assert len(t) == 4
    assert list(t["status"]) == ["ok", "input_error", "ok", "input_error"]
    assert "converter.gfl.pll.ki" in t["message"][1]
    assert math.isnan(t["cct_s"][1])
    # The point (K_p = 20, K_i = 200) is Case 2 itself: the CCT of its own study.
    own = ibrsim.load(case("case2")).cct(tol_s=1e-3)["cct_s"]
    assert t["cct_s"][2] == own
    assert t.attrs["sweep"]["failed"] == 2


def test_without_pandas_the_table_is_numpy_arrays(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas raises ImportError
    t = ibrsim.sweep(sweep_file(tmp_path, BODY, "case2"), out=tmp_path / "out")
    assert isinstance(t, dict)
    assert t["cct_s"].dtype.kind == "f"
    assert list(t["status"]) == ["ok", "input_error", "ok", "input_error"]


def test_a_bad_sweep_file_is_an_input_error(tmp_path):
    with pytest.raises(ibrsim.InputError, match="axes"):
        ibrsim.sweep(sweep_file(tmp_path, 'study = "cct"\n'), out=tmp_path / "out")
    with pytest.raises(ibrsim.InputError, match="threads"):
        ibrsim.sweep(sweep_file(tmp_path, BODY), out=tmp_path / "out", threads=-1)
