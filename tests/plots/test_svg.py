"""deepnav.plots.svg: the DOP figure's scale (a percentile written out to avoid numpy.ma's
import) equals numpy's, bit for bit; the figures are well-formed SVG."""
from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from deepnav.plots.svg import _percentile, dop_svg, skyplot_svg


@pytest.mark.parametrize("n", [1, 2, 3, 7, 200, 1500, 4321])
def test_percentile_is_numpys(n):
    rng = np.random.default_rng(n)
    for k in range(50):
        a = rng.gamma(2.0, 1.5, size=n) * 10.0 ** rng.integers(-3, 3)
        if k % 3 == 0:
            a = np.round(a, 1)                     # ties
        for q in (99.5, 0.0, 12.3, 50.0, 99.9, 100.0):
            assert _percentile(a, q) == float(np.percentile(a, q))


def test_figures_are_svg(tmp_path):
    rng = np.random.default_rng(0)
    E, S = 300, 6
    az = rng.uniform(0, 2 * np.pi, (E, S))
    el = rng.uniform(-0.1, 1.5, (E, S))
    el[50:80, 2] = np.nan
    skyplot_svg(tmp_path / "s.svg", az, el, [f"G{k:02d}" for k in range(S)], el_mask_rad=0.17)
    d = rng.uniform(1, 4, E)
    dop_svg(tmp_path / "d.svg", np.arange(E) * 30.0, {"PDOP": d, "HDOP": d / 2}, n_sats=np.full(E, 8))
    for f in ("s.svg", "d.svg"):
        assert ET.parse(tmp_path / f).getroot().tag.endswith("svg")



def test_escape_is_htmls():
    import html

    from deepnav.plots.svg import escape
    for s in ("a&b<c>\"d'e", "Sky plot 0759", "", "&amp; &lt;", "北斗 <G01>"):
        assert escape(s) == html.escape(s)
