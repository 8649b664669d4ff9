"""Per-system receiver clocks in the tight filter: inter-system bias states.

Scenario: the paper's flight truncated to 60 s, GNSS at 5 Hz from the nominal GPS +
BeiDou constellations (``systems = 'GC'``), ECEF frame, 38 + 1 states. A true
inter-system bias of 30 m is added to every BeiDou pseudorange (a receiver's BeiDou
clock offset against GPS: hardware delay plus the residual BDT-GPST offset). With the
``isb_C`` state the filter estimates it and stays consistent; without it the bias is
either gated out with the satellites of one system (the minority: GPS here, the clock
follows the majority) or, with the gate off, pulls the position.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from deepnav import pipeline as pl
from deepnav.estimation.engine import run_filter
from deepnav.estimation.layout import StateLayout
from deepnav.scenarios.config import load_scenario

DUR = 60.0
ISB = 30.0
BASE = StateLayout.preset("paper38").blocks


@pytest.fixture(scope="module")
def run():
    sc = load_scenario("paper")
    sc = dataclasses.replace(
        sc, duration=DUR, ballistic=dataclasses.replace(sc.ballistic, duration=DUR),
        gnss=dataclasses.replace(sc.gnss, rate=5.0, systems="GC"),
        filter=dataclasses.replace(sc.filter, frame="e", cov_rate_hz=50.0))
    out = {}
    for seed in (21, 22, 23):
        sim = pl.simulate(sc, seed=seed)
        g = pl.seed_streams(seed)
        ep = pl.receiver_epochs(sim)
        bds = np.array([s[0] == "C" for s in ep.sats])
        ep = dataclasses.replace(ep, pr=ep.pr + np.where(bds[None, :] & ep.ok, ISB, 0.0))
        init = pl.initial_state(sim, g["init"], ep)
        out[seed] = (sc, sim, ep, init, bds)
    return out


def _nees_pos(sim, res, t_min=20.0):
    err = pl.compute_errors(sim, res)
    m = res.t >= t_min
    s = res.sigma[m][:, res.layout.pos]
    e = err["pos"][m]
    return float(np.mean(np.sum((e / s) ** 2, 1))), float(np.sqrt(np.mean(np.sum(e ** 2, 1))))


def test_isb_state_estimates_the_bias_and_stays_consistent(run):
    rows = {}
    for seed, (sc, sim, ep, init, bds) in run.items():
        nvis = ep.ok[:, bds].sum(1)
        assert np.median(nvis) >= 3, "the test needs BeiDou satellites in view"
        assert ep.sys_idx is not None and set(np.unique(ep.system_index())) == {0, 2}
        with_isb = dataclasses.replace(sc.filter, layout=StateLayout(BASE + ("isb_C",)))
        res = run_filter(None, sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt, init, with_isb, sc.imu, ep)
        i = with_isb.layout.start("isb_C")
        est, sig = res.isb[-1, 2], res.sigma[-1, i]
        assert abs(est - ISB) < 3 * sig and sig < 2.0, (est, sig)
        nees, rms = _nees_pos(sim, res)
        # the pseudoranges of both systems are used, none gated out
        acc = res.accepted[:, :, 0].sum() / ep.ok.sum()
        assert acc > 0.98, acc
        gate_on = run_filter(None, sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt, init, sc.filter, sc.imu, ep)
        acc_no = gate_on.accepted[:, :, 0].sum() / ep.ok.sum()
        nees_g, rms_g = _nees_pos(sim, gate_on)
        no_gate = dataclasses.replace(sc.filter, gate=0.0)
        biased = run_filter(None, sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt, init, no_gate, sc.imu, ep)
        nees_b, rms_b = _nees_pos(sim, biased)
        rows[seed] = dict(isb=(est, sig), nees=nees, rms=rms, acc_no_isb=acc_no, nees_gated=nees_g,
                          nees_nogate=nees_b, rms_nogate=rms_b)
    print("\n", rows)
    nees = np.mean([r["nees"] for r in rows.values()])
    assert nees < 3 * 2.0, rows               # 3-dof: ~3 when consistent
    for r in rows.values():
        # without the state the gate rejects most of one system (the minority, here GPS:
        # 9 in view against 14 BeiDou; the clock takes the BeiDou offset)...
        assert r["acc_no_isb"] < 0.8
        assert r["nees_nogate"] > 5 * r["nees"]  # ...or, gate off, biases the position
        assert r["rms_nogate"] > 2 * r["rms"]


def test_gps_only_unchanged_by_an_isb_block(run):
    """On a GPS-only table an isb_C state sees no measurement: the solution is that of
    the layout without it (to round-off) and the state keeps its prior."""
    sc, sim, ep, init, bds = run[21]
    gps = dataclasses.replace(ep, ok=ep.ok & ~bds[None, :])
    a = run_filter(None, sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt, init, sc.filter, sc.imu, gps)
    cfg = dataclasses.replace(sc.filter, layout=StateLayout(BASE + ("isb_C",)))
    b = run_filter(None, sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt, init, cfg, sc.imu, gps)
    assert np.abs(a.r - b.r).max() < 1e-6
    assert np.abs(a.v - b.v).max() < 1e-8
    np.testing.assert_allclose(b.sigma[:, cfg.layout.start("isb_C")], cfg.isb_sigma, rtol=1e-12)
    assert np.all(b.isb == 0.0)


def test_isb_in_recording_pass_and_smoother(run):
    """The recording pass (the same engine loop) carries the state; the smoother's
    estimate over the whole run is at least as good as the forward one."""
    from deepnav.estimation.smoother import rts_smooth, run_recording_filter
    sc, sim, ep, init, bds = run[22]
    cfg = dataclasses.replace(sc.filter, layout=StateLayout(BASE + ("isb_C",)))
    rec = run_recording_filter(None, sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt, init, cfg, sc.imu, ep)
    sm = rts_smooth(rec)
    i = cfg.layout.start("isb_C")
    assert abs(rec.ep_isb[-1, 2] - ISB) < 3 * rec.ep_sigma[-1, i]
    assert abs(sm.isb[0, 2] - ISB) < 3 * sm.sigma[0, i]
    assert sm.sigma[0, i] < 0.5 * rec.ep_sigma[0, i]
    assert np.all(sm.isb[:, [0, 1, 3, 4]] == 0.0)


def test_system_index():
    from deepnav.estimation.engine import GnssEpochs
    from deepnav.estimation.layout import system_of
    assert [system_of(s) for s in ("G01", "E11", "C19", "R07", "J02")] == [0, 1, 2, 3, 4]
    assert system_of("S28", 0) == 0
    with pytest.raises(ValueError):
        system_of("S28")
    z = np.zeros((2, 3))
    ep = GnssEpochs(idx=np.array([1, 2]), sat_pos=np.zeros((2, 3, 3)), sat_vel=np.zeros((2, 3, 3)), pr=z, prr=z,
                    pr_sigma=z, prr_sigma=z, ok=z > 1, sats=("G01", "C05", "S28"))
    np.testing.assert_array_equal(ep.system_index(), [[0, 2, 0], [0, 2, 0]])
    with pytest.raises(ValueError):
        dataclasses.replace(ep, sys_idx=np.array([0, 7, 0])).system_index()
