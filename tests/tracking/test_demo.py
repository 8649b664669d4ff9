"""Aiding lowers the PLL bandwidth and the C/N0 needed to keep lock under a 5-g boost."""
import numpy as np

from deepnav.constants import G0
from deepnav.tracking.channel import LoopConfig
from deepnav.tracking.demo import aided_vs_unaided, los_boost_profile, noisy_aiding, track_profile


def test_boost_profile_kinematics():
    p = los_boost_profile(T=1e-3, accel_g=5.0, jerk_g_s=10.0)
    assert abs(p.rhoddot_m_s2.max() - 5.0 * G0) < 1e-6
    assert abs(np.abs(p.jerk_m_s3).max() - 10.0 * G0) < 1e-9
    # range rate is the derivative of range (cubic integration is exact)
    np.testing.assert_allclose(np.diff(p.rho_m) / 1e-3, 0.5 * (p.rhodot_m_s[1:] + p.rhodot_m_s[:-1]),
                               atol=1e-4)


def test_narrow_unaided_loses_lock_aided_keeps_it():
    p = los_boost_profile(T=1e-3)
    un_wide = track_profile(p, 45.0, LoopConfig(pll_bn_hz=18.0), np.random.default_rng(1))
    un_narrow = track_profile(p, 45.0, LoopConfig(pll_bn_hz=3.0), np.random.default_rng(1))
    cfg = LoopConfig(pll_bn_hz=3.0, carrier_aiding=True)
    ai = track_profile(p, 45.0, cfg, np.random.default_rng(1),
                       noisy_aiding(p, np.random.default_rng(2), config=cfg))
    assert un_wide.kept and not un_narrow.kept and ai.kept


def test_aiding_lowers_min_bandwidth_and_min_cn0():
    r = aided_vs_unaided(cn0_dbhz=45.0, unaided_bn_hz=18.0, aided_bn_hz=3.0)
    print("\n", {k: round(v, 3) for k, v in r.items()})
    assert r["aided_min_bn_hz"] < 0.5 * r["unaided_min_bn_hz"]
    assert r["aided_min_cn0_dbhz"] < r["unaided_min_cn0_dbhz"] - 3.0
