"""Cycle-slip detection (gnss/cycle_slips.py, issue 20): simulated carrier phase with known
injected slips of 1 and 0.5 cycle (20 seeds each, vehicle at 1 Hz single-frequency with
Doppler, pedestrian at 4 Hz dual-frequency), the real station 0759 RINEX (L1/L2, 30 s,
no Doppler) with and without injected slips, and the real u-blox walk."""
from __future__ import annotations

import dataclasses
import os
import warnings
from pathlib import Path

import numpy as np
import pytest

from deepnav.constants import C_LIGHT, F_L1, F_L2
from deepnav.gnss.cycle_slips import FLAG_DOPPLER, FLAG_GF, FLAG_LLI, detect_slips, phase_signals
from deepnav.gnss.rinex_obs import ObsData, read_rinex_obs

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(os.environ.get("DEEPNAV_SHARED_DATA", ROOT.parent / "shared" / "data"))
STATION = DATA / "station-0759-2005-04-02" / "07590920.05o"
UBX = DATA / "ubx-2025-08-28" / "gnss_1730.ubx"
LAM1, LAM2 = C_LIGHT / F_L1, C_LIGHT / F_L2
SLIP = 1 | 2 | FLAG_DOPPLER | FLAG_GF


def need(p: Path) -> Path:
    if not p.exists():
        pytest.skip(f"shared real data not available: {p}")
    return p


def simulate(seed, kind, n_slips=40, S=8):
    """Carrier phase (cycles, grows with the range) and Doppler (Hz, ``-range rate /
    lambda``) of S GPS satellites; a random integer ambiguity per satellite and signal;
    tracking noise from C/N0 (PLL, B_n 10 Hz: sigma_L = sqrt(B_n / C/N0) / 2 pi cycles;
    Doppler 0.02-0.08 Hz); receiver clock drift 50 m/s; ionosphere drifting 1 mm/s.
    ``kind`` 'vehicle' (1 Hz, 15 m/s on a 200 m circle) or 'pedestrian' (4 Hz, 1.4 m/s
    with a 2 Hz, 3 cm step bounce). Returns (ObsData, injected {(k, j, code): cycles})."""
    rng = np.random.default_rng(seed)
    dt, E = (1.0, 600) if kind == "vehicle" else (0.25, 1200)
    t = np.arange(E) * dt
    u = rng.normal(size=(S, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    if kind == "vehicle":
        w = 15.0 / 200.0
        p = np.stack([200 * np.cos(w * t), 200 * np.sin(w * t), 0 * t], 1)
        v = np.stack([-15 * np.sin(w * t), 15 * np.cos(w * t), 0 * t], 1)
    else:
        wb = 2 * np.pi * 2.0
        p = np.stack([1.4 * t, 0.03 * np.sin(wb * t), 0.03 * np.sin(wb * t + 1)], 1)
        v = np.stack([1.4 + 0 * t, 0.03 * wb * np.cos(wb * t), 0.03 * wb * np.cos(wb * t + 1)], 1)
    v0, a0 = rng.uniform(-800, 800, S), rng.uniform(-0.2, 0.2, S)
    rng0 = rng.uniform(2.0e7, 2.5e7, S)
    rho = rng0 + v0 * t[:, None] + 0.5 * a0 * t[:, None] ** 2 - p @ u.T
    rdot = v0 + a0 * t[:, None] - v @ u.T
    clk, clk_dot = 50.0 * t[:, None], 50.0
    ion = rng.uniform(2, 10, S) + 1e-3 * t[:, None]
    cn0 = 10 ** (rng.uniform(35, 50, S) / 10)
    sl = np.sqrt(10.0 / cn0) / (2 * np.pi)
    sd = rng.uniform(0.02, 0.08, S)
    g = (F_L1 / F_L2) ** 2
    N1, N2 = rng.integers(-10 ** 6, 10 ** 6, S), rng.integers(-10 ** 6, 10 ** 6, S)
    L1 = (rho + clk - ion) / LAM1 + N1 + sl * rng.normal(size=(E, S))
    L2 = (rho + clk - g * ion) / LAM2 + N2 + 1.3 * sl * rng.normal(size=(E, S))
    D1 = -(rdot + clk_dot - 1e-3) / LAM1 + sd * rng.normal(size=(E, S))
    D2 = -(rdot + clk_dot - g * 1e-3) / LAM2 + sd * rng.normal(size=(E, S))
    injected = {}
    codes = ("L1",) if kind == "vehicle" else ("L1", "L2")
    while len(injected) < n_slips:
        k, j, c = int(rng.integers(3, E)), int(rng.integers(S)), codes[int(rng.integers(len(codes)))]
        if any(abs(k - kk) < 3 and j == jj for kk, jj, _ in injected):
            continue
        injected[(k, j, c)] = rng.choice([-1.0, -0.5, 0.5, 1.0])
    for (k, j, c), n in injected.items():
        (L1 if c == "L1" else L2)[k:, j] += n
    obs = {"L1": L1, "D1": D1, "C1": rho + clk + ion}
    if kind == "pedestrian":
        obs.update(L2=L2, D2=D2, P2=rho + clk + g * ion)
    blank = np.full((E, S), -1, np.int8)
    od = ObsData(2.11, "SIM", np.full(3, np.nan), dt, {"G": tuple(obs)}, "GPS",
                 np.full(E, 2300), 3600.0 + t, np.zeros(E, np.int64), np.full(E, np.nan),
                 tuple(f"G{j + 1:02d}" for j in range(S)), obs, {k: blank.copy() for k in obs},
                 {k: blank.copy() for k in obs})
    return od, injected


@pytest.mark.parametrize("kind", ["vehicle", "pedestrian"])
def test_simulated_slips_detected(kind):
    """20 seeds x 40 slips (+-1, +-0.5 cycle, no receiver flag): >= 99 % detected on the
    slipped signal at the slipped epoch; epochs with a false alarm (a satellite flagged
    where nothing was injected) <= 0.1 %."""
    hit = n = false_ep = epochs = 0
    half_hit = half_n = 0
    for seed in range(20):
        od, inj = simulate(seed, kind)
        res = detect_slips(od)
        band = {"L1": ("G", "L1"), "L2": ("G", "L2")}
        for (k, j, c), cyc in inj.items():
            ok = bool(res.flags[band[c]][k, j] & SLIP)
            hit += ok
            n += 1
            if abs(cyc) == 0.5:
                half_hit += ok
                half_n += 1
        any_flag = np.zeros((od.n_epochs, len(od.sats)), bool)
        for f in res.flags.values():
            any_flag |= (f & SLIP) > 0
        for k, j, _ in inj:
            any_flag[k, j] = False
        false_ep += int(any_flag.any(axis=1).sum())
        epochs += od.n_epochs
    assert half_n > 200
    assert hit / n >= 0.99 and half_hit / half_n >= 0.99, (hit, n, half_hit, half_n)
    assert false_ep / epochs <= 0.001, (false_ep, epochs)


def test_simulated_tests_that_found_them():
    """Vehicle single frequency: the Doppler test finds the slips; pedestrian: the GF
    test (its 4 Hz step bounce leaves the Doppler integration decimetres off)."""
    od, inj = simulate(1, "vehicle")
    res = detect_slips(od)
    assert all(res.flags[("G", "L1")][k, j] & FLAG_DOPPLER for k, j, _ in inj)
    od, inj = simulate(1, "pedestrian")
    res = detect_slips(od)
    assert all(res.flags[("G", c[:2])][k, j] & FLAG_GF for k, j, c in inj)
    s = res.slips[0]
    assert s.sat.startswith("G") and s.signal.startswith("G L") and s.tests


# ----------------------------------------------------------------- the simulator's own output
def _simulator_case(kind):
    """(track, nav, t0, error config, rate, visibility) of a preset trajectory with the
    carrier phase on and slips: 'vehicle' the aircraft preset (10 Hz, climb and turns),
    'pedestrian' walk-consumer (5 Hz, 2 Hz steps, tight turns, stops), both at their
    preset GNSS rate; Doppler noise 0.02 m/s (0.1 Hz, a carrier-aided receiver's; the
    presets' 0.1 m/s is a code-grade rate: docs/carrier_phase.md gives the figures)."""
    from deepnav import pipeline as P
    from deepnav.gnss.observables import ReceiverTrack
    from deepnav.gnss.visibility import VisibilityConfig
    from deepnav.scenarios.config import load_scenario
    sc = load_scenario("aircraft" if kind == "vehicle" else "walk-consumer")
    t0 = P.GpsTime.from_datetime(sc.gnss.start, "gpst")
    truth = P.make_truth(sc)
    idx = np.arange(truth.n_samples if kind == "pedestrian" else int(300 / truth.dt) + 1)   # aircraft: 300 s
    cfg = dataclasses.replace(sc.gnss.errors, carrier_phase=True, slip_prob=0.005, slip_half_fraction=0.5,
                              prr_sigma_m_s=0.02)
    return (ReceiverTrack.from_truth(truth, idx), P.make_nav(sc, t0), t0, cfg, sc.gnss.rate,
            VisibilityConfig(el_mask=sc.gnss.el_mask))


@pytest.mark.parametrize("kind", ["vehicle", "pedestrian"])
def test_simulator_slips_detected(kind, tmp_path):
    """simulate_observables with silent slips (probability 0.005 per satellite and epoch,
    half of them half cycles, no LLI) over 20 seeds, detect_slips on its L1 phase and
    Doppler (observation_data: the RINEX content; seed 0 also through the written file,
    same result): >= 99 % of the 1-cycle and of the half-cycle slips found at their epoch
    and satellite, epochs with a false alarm <= 0.1 %."""
    from deepnav.gnss.observables import simulate_observables
    from deepnav.gnss.rinex_obs_writer import observation_data, write_rinex_obs
    track, nav, t0, cfg, rate, vis = _simulator_case(kind)
    found = {0.5: [0, 0], 1.0: [0, 0]}
    false_ep = epochs = 0
    for seed in range(20):
        tb = simulate_observables(track, nav, t0, cfg, np.random.default_rng(seed), rate_hz=rate, vis=vis)
        od = observation_data(tb)
        res = detect_slips(od)
        if seed == 0:
            write_rinex_obs(tb, tmp_path / "sim.rnx")
            back = detect_slips(read_rinex_obs(tmp_path / "sim.rnx"))
            assert np.array_equal(back.flags[("G", "L1")], res.flags[("G", "L1")])
        flagged = (res.flags[("G", "L1")] & SLIP) > 0
        truth = np.zeros(flagged.shape)
        e = np.unique(tb["k"], return_inverse=True)[1]
        j = np.searchsorted(np.array(od.sats), tb["sat"])
        truth[e, j] = tb["slip_cycles"]
        for size, c in found.items():
            m = np.abs(truth) == size
            c[0] += int(np.sum(flagged & m))
            c[1] += int(m.sum())
        false_ep += int((flagged & (truth == 0)).any(axis=1).sum())
        epochs += flagged.shape[0]
    assert found[0.5][1] > 200 and found[1.0][1] > 200, found
    for size, (hit, n) in found.items():
        assert hit / n >= 0.99, (kind, size, hit, n)
    assert false_ep / epochs <= 0.001, (kind, false_ep, epochs)


@pytest.fixture(scope="module")
def station():
    return read_rinex_obs(need(STATION))


def test_station_0759_slips(station):
    """The real 0759 file (Trimble 5700, static, L1/L2, 30 s, no Doppler): the slips
    found are those the receiver flagged (LLI bit 0, 13 cells); the GF test finds no
    other (no false alarm over 1868 phase cells)."""
    res = detect_slips(station)
    c = res.counts()
    assert c == {"lli": 13}, c
    flagged = sum(int(np.sum((station.lli[k][1:] >= 0) & (station.lli[k][1:] & 1 == 1)
                             & np.isfinite(station.obs[k][1:]))) for k in ("L1", "L2"))
    assert flagged >= 13


@pytest.mark.parametrize("cycles", [1.0, 0.5, -0.5])
def test_station_0759_injected_slip(station, cycles):
    """A slip added to the real L1 of each GPS satellite in turn at epoch 60 (no LLI):
    found by the GF test at that epoch on that satellite, and nowhere else."""
    base = detect_slips(station)
    found = 0
    for j, sat in enumerate(station.sats):
        L1 = station.obs["L1"]
        if not (np.isfinite(L1[55:65, j]).all() and np.isfinite(station.obs["L2"][55:65, j]).all()):
            continue
        obs = dict(station.obs)
        obs["L1"] = L1.copy()
        obs["L1"][60:, j] += cycles
        od = ObsData(station.version, "", station.approx_pos_e, 30.0, station.obs_types, "GPS",
                     station.week, station.sow, station.flag, station.rx_clock_s, station.sats,
                     obs, station.lli, station.ssi)
        res = detect_slips(od)
        assert res.flags[("G", "L1")][60, j] & FLAG_GF, (sat, cycles)
        assert len(res.slips) == len(base.slips) + 2, (sat, [s for s in res.slips if s not in base.slips])
        found += 1
    assert found >= 6


@pytest.fixture(scope="module")
def walk():
    from deepnav.gnss.ubx import read_ubx
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return read_ubx(need(UBX))


def test_ubx_phase_sign_against_doppler(walk):
    """u-blox cpMes grows with the range: ``dL = -D dt`` to 0.1 cycle (median) where the
    opposite sign is hundreds of cycles off."""
    s = phase_signals(walk.obs)[("G", "L1")]
    dL = np.diff(s.L, axis=0)
    dd = 0.25 * (s.D[1:] + s.D[:-1]) / 2
    ok = np.isfinite(dL + dd)
    assert ok.sum() > 3000
    assert np.median(np.abs(dL + dd)[ok]) < 0.1 and np.median(np.abs(dL - dd)[ok]) > 100


def test_ubx_walk_slips_reported(walk):
    """The real hand-held u-blox walk (4 Hz, GPS/Galileo/BeiDou, 7 phase signals): every
    receiver loss of lock after a signal's first epoch is a reported slip ('lli'), and
    the counts by test are stated (docs/carrier_phase.md)."""
    res = detect_slips(walk.obs)
    c = res.counts()
    n_lli = 0
    for key, f in res.flags.items():
        n_lli += int(np.sum((f & FLAG_LLI) > 0))
    assert c["lli"] == n_lli and n_lli > 100
    cells = sum(int(np.isfinite(s.L).sum()) for s in phase_signals(walk.obs).values())
    assert cells > 25000 and len(res.slips) < 0.05 * cells
    assert c == {"lli": 197, "half-cycle": 111, "doppler": 922, "gf": 332}, c
