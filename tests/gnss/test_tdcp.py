"""TDCP displacement (gnss/tdcp.py, issue 20): (a) a simulated constant-velocity receiver
(phase from the broadcast orbits and clocks of the real 0759 navigation file, integer
ambiguities, receiver clock drift, 2 mm white phase noise) recovers its velocity to
< 1 mm/s; (b) the real static station 0759 (Trimble 5700, L1, 30 s): displacement-rate
rms <= 5 mm/s; (c) a 1-cycle L1 slip without LLI is caught (slip detector, or the
residual check when the detector is bypassed) instead of moving the displacement."""
from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np
import pytest

from deepnav.constants import C_LIGHT, F_L1
from deepnav.gnss.cycle_slips import detect_slips
from deepnav.gnss.rinex_nav import read_rinex_nav
from deepnav.gnss.rinex_obs import ObsData, read_rinex_obs
from deepnav.gnss.sat_geometry import solve_transmit_ecef
from deepnav.gnss.tdcp import iono_change, tdcp_displacements
from deepnav.time import GpsTime

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(os.environ.get("DEEPNAV_SHARED_DATA", ROOT.parent / "shared" / "data"))
STATION = DATA / "station-0759-2005-04-02"
R0 = np.array([-3976219.5082, 3382372.5671, 3652512.9849])
LAM1 = C_LIGHT / F_L1


def need(p: Path) -> Path:
    if not p.exists():
        pytest.skip(f"shared real data not available: {p}")
    return p


@pytest.fixture(scope="module")
def station():
    d = need(STATION)
    return read_rinex_obs(d / "07590920.05o"), read_rinex_nav(d / "07590920.05n")


def _simulate(nav, sats, v, E=40, dt=30.0, seed=1):
    """Receiver ``R0 + v t`` (true time t), clock ``1e-4 s + 1e-6 t`` (300 m/s drift);
    tags ``t + dt_r``; L1 (cycles, grows with range) = (rho + c dt_r - c dt_s + lambda N
    + 2 mm noise) / lambda, C1 the same without N and noise (0.3 m noise)."""
    rng = np.random.default_rng(seed)
    t0 = GpsTime(1316, 518400.0)
    t = np.arange(E) * dt
    dtr = 1e-4 + 1e-6 * t
    r = R0 + np.outer(t, v)
    L = np.full((E, len(sats)), np.nan)
    C = np.full_like(L, np.nan)
    for j, s in enumerate(sats):
        tx = solve_transmit_ecef(nav, s, t0, t, r)
        rho = np.linalg.norm(tx.r - r, axis=-1)
        up = r / np.linalg.norm(r, axis=-1)[:, None]
        vis = np.sum((tx.r - r) * up, axis=-1) / rho > np.sin(np.radians(5.0))
        base = rho + C_LIGHT * (dtr - tx.clk_s)
        L[vis, j] = (base[vis] + rng.normal(0, 0.002, vis.sum())) / LAM1 + rng.integers(-10**6, 10**6)
        C[vis, j] = base[vis] + rng.normal(0, 0.3, vis.sum())
    lli = np.zeros(L.shape, np.int8)
    obs = ObsData(2.1, "SIM", R0, dt, {"G": ["L1", "C1"]}, "GPS", np.full(E, 1316),
                  518400.0 + t + dtr, np.zeros(E, int), np.full(E, np.nan), tuple(sats),
                  {"L1": L, "C1": C}, {"L1": lli, "C1": lli.copy()}, {})
    return obs, r


def test_synthetic_constant_velocity(station):
    obs0, nav = station
    v = np.array([8.0, -5.0, 3.0])
    obs, r_true = _simulate(nav, obs0.sats, v)
    r_app = r_true + np.array([1.0, -1.0, 1.0])          # 1.7 m linearization error
    res = tdcp_displacements(obs, nav, r_app, tropo=False)   # no troposphere simulated
    ok = np.isfinite(res.rate)
    assert ok.sum() == obs.n_epochs - 1
    err = np.linalg.norm(res.dr / res.dt[:, None] - v, axis=1)
    print(f"synthetic: velocity error rms {1e3 * np.sqrt(np.mean(err ** 2)):.3f} mm/s, "
          f"max {1e3 * err.max():.3f} mm/s, median sats {np.median([len(s) for s in res.sats])}")
    assert err.max() < 1e-3
    # the receiver clock drift (300 m/s) is the clock term
    assert np.allclose(res.dclk / res.dt, 1e-6 * C_LIGHT, atol=1e-3)
    assert not res.excluded and not res.slipped


def test_station_static_rate_rms(station):
    obs, nav = station
    res = tdcp_displacements(obs, nav, R0)
    gf = tdcp_displacements(obs, nav, R0, iono="gf")
    n = int(np.isfinite(res.rate).sum())
    dI = iono_change(obs)
    print(f"0759 L1 TDCP: {n} pairs, rate rms {1e3 * res.rate_rms():.2f} mm/s, max "
          f"{1e3 * np.nanmax(res.rate):.2f} mm/s, residual rms median "
          f"{1e3 * np.nanmedian(res.rms):.1f} mm, RAIM exclusions {len(res.excluded)}, "
          f"slip-flagged cells {len(res.slipped)}; ionosphere change (GF) rms "
          f"{1e3 * np.sqrt(np.nanmean(dI ** 2)):.1f} mm/30 s; with iono='gf': rate rms "
          f"{1e3 * gf.rate_rms():.2f} mm/s")
    assert n >= 110                                      # solved, not skipped
    assert res.rate_rms() <= 5e-3
    assert gf.rate_rms() <= 5e-3


def _with_slip(obs, j, k, cycles=1.0):
    L = obs.obs["L1"].copy()
    L[k:, j] += cycles
    return dataclasses.replace(obs, obs=dict(obs.obs, L1=L))


def _without(obs, j, k):
    L = obs.obs["L1"].copy()
    L[k, j] = np.nan
    return dataclasses.replace(obs, obs=dict(obs.obs, L1=L))


def test_injected_slip_caught(station):
    obs, nav = station
    clean = tdcp_displacements(obs, nav, R0)
    k, p = 60, 59                                        # slip at epoch k, pair index p
    used = clean.sats[p]
    assert len(used) >= 6
    for sat in used:
        j = obs.sat_index(sat)
        bad = _with_slip(obs, j, k)
        res = tdcp_displacements(bad, nav, R0)           # detector + residual check
        caught = (float(obs.sow[k]), sat) in res.slipped or \
            any(e[:2] == (float(obs.sow[k]), sat) for e in res.excluded)
        assert caught, sat
        assert sat not in res.sats[p]
        ref = tdcp_displacements(_without(obs, j, k), nav, R0)   # the satellite not observed
        assert np.linalg.norm(res.dr[p] - ref.dr[p]) < 1e-6, sat
    # the detector bypassed (flags of the clean file): the residual check alone, on the
    # satellite G24 (6 satellites in the pair: the check detects a slip on any of them, the
    # residual rms going from 17 to 46-64 mm, but identifies it on 3 of 6 only, see
    # docs/carrier_phase.md); without the check the slip moves the displacement
    slips_clean = detect_slips(obs)
    sat = "G24"
    assert sat in used
    bad = _with_slip(obs, obs.sat_index(sat), k)
    raim = tdcp_displacements(bad, nav, R0, slips=slips_clean)
    none = tdcp_displacements(bad, nav, R0, slips=slips_clean, raim_k=np.inf)
    moved = np.linalg.norm(none.dr[p] - clean.dr[p])
    print(f"slip on {sat} (detector bypassed): excluded {raim.excluded}, displacement "
          f"moved {1e3 * moved:.0f} mm without the residual check, "
          f"{1e3 * np.linalg.norm(raim.dr[p] - clean.dr[p]):.1f} mm with it")
    assert moved > 0.05
    assert [e[1] for e in raim.excluded] == [sat]
    ref = tdcp_displacements(_without(obs, obs.sat_index(sat), k), nav, R0)
    assert np.linalg.norm(raim.dr[p] - ref.dr[p]) < 1e-6
