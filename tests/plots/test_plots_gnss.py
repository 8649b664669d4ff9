"""The cycle-slip figure (plots/gnss.slip_plot): a non-empty PNG from a SlipResult of the
simulator's own slipped phase, with and without the observations, and for no slip."""
from __future__ import annotations

import dataclasses

import numpy as np

from deepnav import pipeline as P
from deepnav.gnss.cycle_slips import SlipResult, detect_slips
from deepnav.gnss.observables import ReceiverTrack, simulate_observables
from deepnav.gnss.rinex_obs_writer import observation_data
from deepnav.plots.gnss import slip_plot
from deepnav.scenarios.config import load_scenario

PNG = b"\x89PNG\r\n\x1a\n"


def test_slip_plot_writes_png(tmp_path):
    sc = load_scenario("walk")
    t0 = P.GpsTime.from_datetime(sc.gnss.start, "gpst")
    cfg = dataclasses.replace(sc.gnss.errors, carrier_phase=True, slip_prob=0.01, slip_flag_fraction=0.3,
                              half_cycle_epochs=2, prr_sigma_m_s=0.02)
    tb = simulate_observables(ReceiverTrack.from_truth(P.make_truth(sc)), P.make_nav(sc, t0), t0, cfg,
                              np.random.default_rng(2), rate_hz=5.0)
    od = observation_data(tb)
    res = detect_slips(od)
    c = res.counts()
    assert c.get("lli", 0) > 0 and c.get("half-cycle", 0) > 0 and c.get("doppler", 0) > 0
    for name, obs in (("with_obs.png", od), ("slips_only.png", None)):
        p = tmp_path / name
        slip_plot(p, res, obs)
        data = p.read_bytes()
        assert data[:8] == PNG and len(data) > 5000, name
    p = tmp_path / "none.png"
    slip_plot(p, SlipResult(flags={}, slips=[], arcs_started=0))
    assert p.read_bytes()[:8] == PNG
    assert sorted(x.name for x in tmp_path.iterdir()) == ["none.png", "slips_only.png", "with_obs.png"]
