"""Federated deep loop fused every aiding interval = the centralized loop, including the
navigation-aided narrow start (deep/loop.py ``_ClosedLoop.aiding_covariance``).

Why equality is the right expectation: with fusion-reset after every measurement epoch,
Carlson's fusion is algebraically the centralized information update (module doc of
deepnav.estimation.federated), so after every epoch the master's state and P equal the
centralized ones up to round-off of the scaled information-form inversions, and every
local's nominal state equals the master's. The channels are therefore aided from the
same solution, and a channel re-initialised after the initial convergence must take
the same narrow/wide start decision from the same (fused) Doppler sigma. The chi-square
gate is switched off: the locals gate against their own P/beta (estimation/federated.py),
a known, separate difference. Tolerances: 1e-6 m / 1e-8 m/s on the navigation error
(the filter's position sigma is ~0.1-1 m, so the difference is round-off, not physics),
1e-9 relative on the Doppler sigma (same P to round-off).
"""
from __future__ import annotations

import dataclasses as dc

import numpy as np
import pytest

from deepnav import deep
from deepnav import pipeline as pl
from deepnav.deep.loop import _ClosedLoop
from deepnav.scenarios.config import load_scenario

T_END = 5.0
J_REINIT = 400          # t = 4.0 s, after DeepConfig.initial_wide_s = 3 s


@pytest.fixture(scope="module")
def runs():
    sim = deep.simulate_deep(load_scenario("paper"), 1, t_end=T_END + 0.5)
    osc = sim.scenario.gnss.errors.clock.oscillator
    fc = dc.replace(sim.scenario.filter, clk_h0=osc.h0, clk_hm2=osc.h_m2, gate=0.0)
    out = {}
    for name, kw in (("cen", {}), ("fed", {"filter": "federated", "fusion_period_s": 0.01, "fed_groups": 4})):
        cfg = deep.DeepConfig(mode="aided", record=False, t_end=T_END, **kw)
        lp = _ClosedLoop(sim, cfg, 5, fc)
        sig, narrow = [], []
        for j in range(lp.E):
            if j == J_REINIT:           # re-initialise every tracking channel from the prediction
                lp.predict(j)
                for i in np.nonzero(lp.ch_sat >= 0)[0]:
                    sig.append(lp.doppler_sigma_hz(i))
                    lp.init_channel(i, lp.ch_sat[i], j)
                    narrow.append(bool(lp.narrow_start[i]))
                # epoch() predicts again: same filter state, same prediction
            assert lp.epoch(j)
        res = lp.ses.result()
        out[name] = (lp, np.array(sig), np.array(narrow), pl.compute_errors(sim, res), res)
    return out


def test_reinitialised_channels_start_narrow_from_the_fused_sigma(runs):
    lc, sc_, nc, _, _ = runs["cen"]
    lf, sf, nf, _, _ = runs["fed"]
    assert lf.G == 4 and lf.ses.n_fusions == lf.E
    assert sc_.size >= 4 and np.all(np.isfinite(sf))
    assert np.allclose(sf, sc_, rtol=1e-9, atol=0.0)
    assert nc.all(), "centralized: a 4-s re-initialisation is expected to start narrow"
    assert np.array_equal(nf, nc)
    assert lf.n_aided_starts == lc.n_aided_starts and lf.n_wide_starts == lc.n_wide_starts


def test_federated_fused_every_epoch_matches_centralized_through_a_reinit(runs):
    _, _, _, ec, rc = runs["cen"]
    lf, _, _, ef, rf = runs["fed"]
    assert np.abs(ef["pos"] - ec["pos"]).max() < 1e-6
    assert np.abs(ef["vel"] - ec["vel"]).max() < 1e-8
    assert np.all(np.abs(rf.sigma[-1] / rc.sigma[-1] - 1.0) < 1e-6)


def test_between_fusions_the_local_bound_is_used(runs):
    """Fusion every 2 epochs: after an odd epoch the locals have run on their own (the
    master only propagated), so a channel's aiding covariance is its local's P_g (Carlson's
    conservative bound); after a fusion-reset epoch, the fused P of the master."""
    lp = runs["fed"][0]
    sim = lp.sim
    cfg = deep.DeepConfig(mode="aided", record=False, t_end=0.5, filter="federated", fusion_period_s=0.02)
    lp2 = _ClosedLoop(sim, cfg, 5, None)
    lp2.epoch(0)
    assert lp2.ses.n_epochs == 1 and lp2.ses.n_fusions == 0
    P_loc = lp2.ses.locals[lp2.grp[0]].P
    assert lp2.aiding_covariance(0) is P_loc
    lp2.epoch(1)
    assert lp2.ses.n_fusions == 1 and lp2.aiding_covariance(0) is lp2.ses.P
