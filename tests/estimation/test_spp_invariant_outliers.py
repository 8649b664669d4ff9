"""The never-worse-than-SPP check's scatter form leaves out single-point outliers (a fix
farther than 3 sqrt 2 x its predicted scatter from the filter), at most 5 % of the epochs;
a filter that has left the fixes is judged on all of them."""
import numpy as np

from deepnav.estimation.integrity import spp_invariant


def _case(n=40, seed=1):
    rng = np.random.default_rng(seed)
    r_s = rng.normal(0.0, 1.0, (n, 3))             # SPP scatter 1 m per axis
    r_f = np.zeros((n, 3))                          # the filter at the truth
    cov = np.repeat(np.eye(3)[None], n, 0)          # predicted: 1 m per axis
    return r_f, r_s, cov


def test_one_outlier_fix_is_left_out():
    r_f, r_s, cov = _case()
    ok0 = spp_invariant(r_f, r_s, None, cov)
    assert ok0["ok"] and ok0["spp_outliers_left_out"] == 0
    r_s[0] = [19.0, 0.0, 0.0]                       # one bad fix (station 0759's first epoch)
    out = spp_invariant(r_f, r_s, None, cov)
    assert out["spp_outliers_left_out"] == 1 and out["ok"]
    assert abs(out["filter_minus_spp_rms_m"] - ok0["filter_minus_spp_rms_m"]) < 0.2


def test_filter_off_everywhere_is_still_judged_on_all_epochs():
    r_f, r_s, cov = _case()
    r_f = r_f + np.array([15.0, 0.0, 0.0])          # the filter 15 m off at every epoch
    out = spp_invariant(r_f, r_s, None, cov)
    assert out["spp_outliers_left_out"] == 0 and not out["ok"]
