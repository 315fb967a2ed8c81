"""Every figure of `make figures` is written, is a valid PNG and is not blank."""
import os
import subprocess
import sys

import matplotlib.image as mpimg
import numpy as np

from conftest import SOURCE

FIGURES = ["fig3", "fig6", "fig7", "fig8", "fig12", "fig13", "fig14", "fig15", "fig17", "sweep_case2_cct",
           "sweep_case1_peak", "smallsignal_root_locus", "smallsignal_scr_map"]


def test_every_figure_is_a_non_blank_png(tmp_path):
    out = str(tmp_path / "figures")
    p = subprocess.run([sys.executable, "-m", "ibrsim.figures", out, "--cases",
                        os.path.join(SOURCE, "cases", "paper")], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    for name in FIGURES:
        png = os.path.join(out, name + ".png")
        assert os.path.getsize(png) > 10_000, name
        with open(png, "rb") as f:
            assert f.read(8) == b"\x89PNG\r\n\x1a\n", name
        img = mpimg.imread(png)
        assert img.shape[0] > 300 and img.shape[1] > 300, name
        # Not blank: a good share of the pixels differ from the background.
        gray = img[..., :3].mean(axis=2)
        assert (np.abs(gray - np.median(gray)) > 0.05).mean() > 0.01, name
        assert os.path.getsize(os.path.join(out, name + ".svg")) > 10_000, name
