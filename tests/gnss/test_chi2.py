"""deepnav.gnss.chi2 (the RAIM thresholds without scipy) against scipy.stats."""
import numpy as np
import pytest

from deepnav.gnss.chi2 import chi2_ppf, gammainc_lower


@pytest.mark.parametrize("q", [1e-6, 1e-3, 0.05, 0.5, 0.9, 0.999, 1 - 1e-7])
def test_chi2_ppf_matches_scipy(q):
    stats = pytest.importorskip("scipy.stats")
    k = np.arange(1, 80)
    np.testing.assert_allclose(chi2_ppf(q, k), stats.chi2.ppf(q, k), rtol=1e-9)


def test_gammainc_and_edges():
    special = pytest.importorskip("scipy.special")
    for a in (0.5, 1.0, 3.5, 20.0):
        for x in (0.01, 0.7, 3.0, 25.0, 80.0):
            assert gammainc_lower(a, x) == pytest.approx(float(special.gammainc(a, x)), rel=1e-11, abs=1e-300)
    assert chi2_ppf(0.999, 4) == pytest.approx(18.4668269529, rel=1e-9)     # a table value
    assert np.isnan(chi2_ppf(1.5, 3)) and chi2_ppf(1.0, 3) == np.inf
