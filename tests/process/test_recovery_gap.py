"""process/recovery.py across a bridged gap of the IMU log: the elapsed times of the
re-start (velocity from two fixes, its sigma, the attitude-prior growth) are taken from
the actual sample times, not from sample counts times the nominal interval T."""
import math

import numpy as np

from deepnav.estimation import smoother
from deepnav.estimation.engine import FilterConfig, LooseEpochs, NavInit
from deepnav.estimation.integrity import IntegrityConfig
from deepnav.estimation.layout import StateLayout
from deepnav.process import recovery

T = 0.01
GAP = 10.0                      # s, one bridged interval (sample KG)
KG = 2001


class _FiresOnce:
    """Stand-in monitor: declares a divergence at the first epoch at or after KG, in the
    first pass only."""
    fired = False

    def __init__(self, config):
        pass

    def restarted(self, t, k):
        return _Ev(k, t)

    def update(self, t, nis, na, nr, k):
        if not _FiresOnce.fired and k >= KG:
            _FiresOnce.fired = True
            return _Ev(k, t)
        return None


class _Ev:
    def __init__(self, k, t):
        self.k, self.t, self.stats = k, t, {"firing_since": t}

    def as_dict(self):
        return {"k": self.k, "t": self.t}


def test_restart_velocity_uses_the_actual_interval_across_a_bridged_gap(monkeypatch):
    from deepnav.earth import dcm_en_ned, geodetic_to_ecef
    from deepnav.ins.strapdown import earth_fixed_increments
    n = 3000
    dt = np.full(n, T)
    dt[KG - 1] = GAP                                   # sample KG ends GAP s after sample KG - 1
    lat, lon = np.radians(45.0), np.radians(10.0)
    r0 = np.asarray(geodetic_to_ecef(lat, lon, 100.0), float)
    C_eb = dcm_en_ned(lat, lon)
    dth, dv = earth_fixed_increments(r0, C_eb, dt)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    # fixes every 100 samples and at both ends of the gap; the antenna moves 12 m over the gap
    k = np.unique(np.concatenate([np.arange(100, n + 1, 100), [KG - 1, KG]]))
    fr = np.tile(r0, (k.size, 1))
    fr[k >= KG] += np.array([12.0, 0.0, 0.0])
    fv = np.full((k.size, 3), np.nan)
    meas = LooseEpochs(k, np.concatenate([fr, np.zeros_like(fr)], 1),
                       sigma=np.tile([3.0, 3.0, 3.0, 0.0, 0.0, 0.0], (k.size, 1)))
    cfg = FilterConfig(layout=StateLayout(("pos", "vel", "att", "accel_bias", "gyro_drift")), frame="e",
                       cov_rate_hz=100.0)
    calls = []
    real = smoother.run_recording_filter

    def spy(*a, **kw):
        calls.append((a, kw))
        return real(*a, **kw)
    monkeypatch.setattr(smoother, "run_recording_filter", spy)
    monkeypatch.setattr(recovery, "DivergenceMonitor", _FiresOnce)
    _FiresOnce.fired = False
    icfg = IntegrityConfig()
    rec, events, reinit = recovery.record_with_recovery(dth, dv, T, NavInit(C_eb, np.zeros(3), r0), cfg, None,
                                                        meas, None, (k, fr, fv), dt=dt, config=icfg)
    assert list(reinit) == [KG] and len(calls) == 2
    init2, P2 = calls[1][0][4], calls[1][1]["P0"]
    elapsed = t[KG] - t[KG - 1]
    assert elapsed == GAP
    # velocity from the two fixes over the actual 10 s (not over 1 sample x T = 0.01 s)
    np.testing.assert_allclose(init2.v, [12.0 / GAP, 0.0, 0.0], rtol=1e-12)
    vs = max(icfg.vel_sigma, math.sqrt(2.0) * icfg.pos_sigma / GAP)
    np.testing.assert_allclose(np.sqrt(np.diag(P2)[3:6]), vs, rtol=1e-12)
    # the segment start's time is the actual one too
    assert events[-1]["t"] == t[KG]
