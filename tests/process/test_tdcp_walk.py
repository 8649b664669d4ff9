"""``[gnss] use_tdcp`` on the real u-blox walk with the synthetic consumer hand-held IMU
(issue 20): the described config (examples/describe/ubx_walk_consumer.toml) with and
without TDCP rows, 2 seeds of the IMU. Shown: no divergence; the velocity against the
truth trajectory (the splined NAV-PVT the IMU was made from) not worse; the slips found
reported. NOT met (issue 20 stays open): the growth over the two 15-s outages no worse
than Doppler-only -- seed 1 [3.10, 3.13] -> [2.44, 1.12] m, but seed 2 [1.50, 1.84] ->
[3.31, 1.29] m (printed, not asserted). Not shown either: the issue's 2x velocity gain
against this truth. The truth's own velocity error (the spline misses
the real walker's step bounce, which the phase sees) is of the order of the Doppler-only
filter's error, so it bounds the ratio: measured 0.074 -> 0.058 m/s (seed 1).
"""
from __future__ import annotations

import numpy as np
import pytest

from . import test_consumer_walk as tcw


@pytest.mark.skipif(not tcw.UBX.exists(), reason=f"shared u-blox log not found: {tcw.UBX}")
@pytest.mark.parametrize("seed", [1, 2])
def test_tdcp_walk_velocity_and_slips(tmp_path, seed):
    from deepnav.process import process
    from deepnav.process.config import load_process_config
    gen = tcw._gen()
    csv = tmp_path / "imu.csv"
    truth = gen.make_consumer_walk(tcw.UBX, csv, seed=seed)
    out = {}
    for name, extra in (("doppler", {}), ("tdcp", {"[gnss]": "use_tdcp = true"})):
        res = process(load_process_config(tcw._config(tmp_path, csv, extra)))
        m = tcw.walk_metrics(truth, res)
        rec = res.forward
        t_ep = res.spp.sow[np.asarray(res.ep_rows)]
        tt, rr = truth["t"], truth["r_e"]
        tm = 0.5 * (tt[1:] + tt[:-1])
        v_t = np.stack([np.interp(t_ep, tm, np.diff(rr[:, i]) / np.diff(tt)) for i in range(3)], 1)
        coast = np.zeros(t_ep.size, bool)
        for a, b in res.config.outage.all_windows():
            coast |= (t_ep >= a) & (t_ep <= b + 0.3)
        dv = (rec.ep_v - v_t)[~coast]
        out[name] = dict(m, vel=float(np.sqrt(np.mean(np.sum(dv ** 2, 1)))), info=res.stats["init"])
        assert m["ndiv"] == 0, name
    d, t = out["doppler"], out["tdcp"]
    print(f"seed {seed}: growth {np.round(d['growth'], 2)} -> {np.round(t['growth'], 2)} m, velocity rms "
          f"{d['vel']:.3f} -> {t['vel']:.3f} m/s")
    assert t["vel"] <= d["vel"] * 1.02
    gi = t["info"]["gnss_input"]
    assert gi["phase_cells"] > 1000
    assert gi["slips"]["slips"] > 0 and set(gi["slips"]["by_test"]) <= {"lli", "half-cycle", "doppler", "gf"}
