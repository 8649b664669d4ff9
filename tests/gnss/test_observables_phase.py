"""Simulated carrier phase (gnss/carrier_sim.py through simulate_observables, issue 20):
the model's terms against the truth columns, its sign against the Doppler, the PLL
noise formula and its realized scatter, the slip and LLI process, and that switching
the phase on leaves every other output (and the caller's generator) bit-identical."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from deepnav import pipeline as P
from deepnav.constants import C_LIGHT, F_L1
from deepnav.gnss import carrier_sim as cs
from deepnav.gnss.observables import (
    OBS_COLUMNS,
    PHASE_COLUMNS,
    GnssErrorConfig,
    ReceiverTrack,
    _config_text,
    simulate_observables,
)
from deepnav.gnss.rxclock import ReceiverClockConfig
from deepnav.gnss.visibility import VisibilityConfig
from deepnav.scenarios.config import load_scenario

LAM = C_LIGHT / F_L1


@pytest.fixture(scope="module")
def walk():
    """(track, nav, t0, scenario) of the walk preset (120 s hand-held walk)."""
    sc = load_scenario("walk")
    t0 = P.GpsTime.from_datetime(sc.gnss.start, "gpst")
    return ReceiverTrack.from_truth(P.make_truth(sc)), P.make_nav(sc, t0), t0, sc


def _sim(walk, cfg, seed=1, rate=5.0, **kw):
    tr, nav, t0, sc = walk
    return simulate_observables(tr, nav, t0, cfg, np.random.default_rng(seed), rate_hz=rate,
                                vis=VisibilityConfig(el_mask=sc.gnss.el_mask), **kw)


def test_phase_off_outputs_and_generator_unchanged(walk):
    """Phase on: every pre-existing column bit-identical to phase off, the caller's
    generator left in the same state; phase off: no phase column, and the metadata text
    of the config is the repr without the new fields (as before they existed)."""
    base = dataclasses.replace(walk[3].gnss.errors, multipath=True)
    on = dataclasses.replace(base, carrier_phase=True, slip_prob=0.01, slip_flag_fraction=0.5)
    r_off, r_on = np.random.default_rng(3), np.random.default_rng(3)
    tr, nav, t0, _ = walk
    a = simulate_observables(tr, nav, t0, base, r_off, rate_hz=5.0)
    b = simulate_observables(tr, nav, t0, on, r_on, rate_hz=5.0)
    assert r_off.bit_generator.state == r_on.bit_generator.state
    assert set(a.columns) == set(OBS_COLUMNS) - set(PHASE_COLUMNS)
    assert set(b.columns) == set(OBS_COLUMNS)
    for k in a.columns:
        assert a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k]), k
    assert "carrier_phase" not in a.meta["error_config"] and "slip_prob=0.01" in b.meta["error_config"]
    assert _config_text(base) == a.meta["error_config"] and _config_text(on) == repr(on)
    assert b["lli"].dtype == np.int8 and b["adr_m"].dtype == np.float64


def test_phase_generator_reads_the_state_only():
    rng = np.random.default_rng(11)
    before = rng.bit_generator.state
    g1 = cs.phase_generator(rng).random(4)
    assert rng.bit_generator.state == before
    assert np.array_equal(g1, cs.phase_generator(np.random.default_rng(11)).random(4))
    assert not np.array_equal(g1, cs.phase_generator(np.random.default_rng(12)).random(4))
    assert not np.array_equal(g1[:1], [rng.random()])                 # not rng's own stream
    mt = np.random.Generator(np.random.MT19937(5))                       # array state
    assert np.array_equal(cs.phase_generator(mt).random(3), cs.phase_generator(
        np.random.Generator(np.random.MT19937(5))).random(3))


def test_phase_model_terms_and_doppler_sign(walk):
    """Noise free, slip free: adr - (range + c (dt_r - dt_s) - I + T) is lambda times an
    integer, constant over the pass, |N| <= 1e6; the Doppler-integrated phase change
    ``dL + (D_k + D_k') dt / 2`` (D = -prr / lambda) is ~0 (dL/dt = -D): < 1e-4 cycle
    standing still (2e-6 measured), < 0.3 cycle walking at 5 Hz (the trapezoid's error
    on the steps: 0.22 cycle at most, 0.015 median), while the opposite sign is metres
    off."""
    cfg = dataclasses.replace(GnssErrorConfig.perfect(), iono=True, tropo=True, atmosphere_rates=True,
                              carrier_phase=True, pll_bandwidth_hz=1e-16)
    tb = _sim(walk, cfg)
    geo = tb["range_m"] + C_LIGHT * (tb["rx_clk_s"] - tb["sat_clk_s"]) - tb["iono_m"] + tb["tropo_m"]
    amb = (tb["adr_m"] - geo) / LAM
    assert np.abs(tb["iono_m"]).max() > 1.0
    for s in sorted(set(tb["sat"].tolist())):
        m = tb["sat"] == s
        assert np.abs(amb[m] - np.round(amb[m])).max() < 1e-5, s
        assert np.ptp(np.round(amb[m])) == 0 and abs(amb[m][0]) <= cs.AMBIGUITY_MAX_CYCLES
        L, D, t = tb["adr_m"][m] / LAM, -tb["prr_m_s"][m] / LAM, tb["t_rx_clock_s"][m]
        r = np.diff(L) + 0.5 * (D[1:] + D[:-1]) * np.diff(t)
        wrong = np.diff(L) - 0.5 * (D[1:] + D[:-1]) * np.diff(t)
        static = t[1:] < 9.0                     # the walk starts standing still for 10 s
        assert np.abs(r[static]).max() < 1e-4, (s, np.abs(r[static]).max())
        assert np.median(np.abs(r)) < 0.05 and np.abs(r).max() < 0.3, (s, np.abs(r).max())
        assert np.median(np.abs(wrong)) > 10.0
        assert tb["lli"][m][0] == 1 and not tb["lli"][m][1:].any()
    assert not tb["slip_cycles"].any()


def test_pll_sigma_formula_and_realized_noise(walk):
    """sigma = lambda / 2 pi sqrt(B / cn0 (1 + 1 / (2 T cn0))) by hand at 45 dB-Hz; the
    simulated phase minus its noise-free twin scatters by adr_sigma_m (normalized rms 1
    within 3 %, 4800 rows)."""
    cn0 = 10 ** 4.5
    want = LAM / (2 * math.pi) * math.sqrt(10.0 / cn0 * (1 + 1 / (2 * 0.02 * cn0)))
    assert cs.pll_sigma_m(45.0, LAM, 10.0, 0.02) == pytest.approx(want, rel=1e-12)
    assert want == pytest.approx(0.000537, abs=2e-6)                   # 0.54 mm at 45 dB-Hz
    clk = ReceiverClockConfig(enabled=False)
    cfg = GnssErrorConfig(white_noise=False, clock=clk, iono=False, tropo=False, carrier_phase=True)
    tb = _sim(walk, cfg)
    quiet = _sim(walk, dataclasses.replace(cfg, pll_bandwidth_hz=1e-16))
    assert np.array_equal(np.round((tb["adr_m"] - quiet["adr_m"]) / LAM), np.zeros(len(tb)))  # same N
    z = (tb["adr_m"] - quiet["adr_m"]) / tb["adr_sigma_m"]
    assert len(z) > 4000 and abs(np.sqrt(np.mean(z ** 2)) - 1.0) < 0.03
    s = cs.pll_sigma_m(tb["cn0_dbhz"], LAM, 10.0, 0.02)
    assert np.array_equal(s, tb["adr_sigma_m"])


def test_slips_lli_and_half_cycle_flag(walk):
    """slip_prob 0.02, half 0.5, flagged 0.5, 3-epoch half-cycle flag: the phase differs
    from the slip-free run (same seed: same N and noise) by the running sum of the slips;
    sizes and flags in the drawn proportions; LLI bit 1 over the 3 epochs from a
    half-cycle slip, bit 0 at pass starts and flagged slips only."""
    base = dataclasses.replace(walk[3].gnss.errors, carrier_phase=True)
    cfg = dataclasses.replace(base, slip_prob=0.02, slip_flag_fraction=0.5, half_cycle_epochs=3)
    a, b = _sim(walk, base, seed=4), _sim(walk, cfg, seed=4)
    assert np.array_equal(a["pr_m"], b["pr_m"]) and not a["slip_cycles"].any()
    sl = b["slip_cycles"]
    assert set(np.unique(sl)) <= {-1.0, -0.5, 0.0, 0.5, 1.0}
    n = np.count_nonzero(sl)
    assert 0.015 * len(b) < n < 0.025 * len(b)
    assert 0.4 < np.mean(np.abs(sl[sl != 0]) == 0.5) < 0.6
    flagged = (b["lli"][sl != 0] & 1) == 1
    assert 0.4 < flagged.mean() < 0.6
    for s in sorted(set(b["sat"].tolist())):
        m = b["sat"] == s
        jump = (b["adr_m"][m] - a["adr_m"][m]) / LAM
        assert np.allclose(jump, np.cumsum(sl[m]), atol=1e-6), s
        ll, ss = b["lli"][m], sl[m]
        half = np.zeros(ll.size, bool)
        for k in np.flatnonzero(np.abs(ss) == 0.5):
            half[k:k + 3] = True
        assert np.array_equal((ll & 2) == 2, half), s
        assert ll[0] & 1 and not ((ll[1:] & 1).astype(bool) & (ss[1:] == 0)).any()


def test_new_pass_new_ambiguity():
    """A satellite lost and found again starts a new pass: a new N, LLI bit 0 at both
    first epochs, NaN and no slip while not tracked, slips never at a pass start."""
    rng = np.random.default_rng(2)
    vis = np.r_[np.ones(50, bool), np.zeros(10, bool), np.ones(40, bool)]
    model = cs.PhaseModel(slip_prob=1.0, bandwidth_hz=1e-16)
    out = cs.simulate_phase(model, rng, LAM, np.zeros(100), np.full(100, 45.0), vis)
    adr, lli, sl = out["adr_m"], out["lli"], out["slip_cycles"]
    assert np.isnan(adr[50:60]).all() and not sl[50:60].any() and not lli[50:60].any()
    assert np.flatnonzero(lli & 1).tolist() == [0, 60]
    assert sl[0] == 0 and sl[60] == 0 and np.all(sl[1:50] != 0) and np.all(sl[61:] != 0)
    n1, n2 = adr[0] / LAM, adr[60] / LAM
    assert abs(n1 - np.round(n1)) < 1e-9 and abs(n2 - np.round(n2)) < 1e-9 and round(n1) != round(n2)
    assert np.allclose(adr[60:] / LAM - n2, np.cumsum(sl[60:]))


@pytest.mark.parametrize("field,value", [("slip_prob", 1.5), ("slip_half_fraction", -0.1),
                                         ("slip_flag_fraction", 2.0), ("pll_bandwidth_hz", 0.0),
                                         ("pll_integration_s", -1.0), ("half_cycle_epochs", 1.5)])
def test_config_refuses_bad_values(field, value):
    with pytest.raises(ValueError, match=field):
        GnssErrorConfig(**{field: value})


def test_glonass_phase_refused():
    with pytest.raises(ValueError, match="R01"):
        cs.carrier_frequency_hz("R01")
    assert cs.wavelength_m("C01") == pytest.approx(C_LIGHT / 1561.098e6)


def test_scenario_keys(tmp_path):
    """The [gnss] keys reach GnssErrorConfig (units converted); out of range is refused
    naming the key."""
    from deepnav.scenarios.config import ScenarioError
    p = tmp_path / "s.toml"
    p.write_text('extends = "walk"\n[gnss]\ncarrier_phase = true\npll_bandwidth_hz = "15 Hz"\n'
                 'pll_integration_s = "10 ms"\nslip_prob = 0.01\nslip_half_fraction = 0.25\n'
                 'slip_flag_fraction = 0.5\nhalf_cycle_epochs = 4\n')
    e = load_scenario(p).gnss.errors
    assert (e.carrier_phase, e.pll_bandwidth_hz, e.pll_integration_s, e.slip_prob, e.slip_half_fraction,
            e.slip_flag_fraction, e.half_cycle_epochs) == (True, 15.0, pytest.approx(0.01), 0.01, 0.25, 0.5, 4)
    p.write_text('extends = "walk"\n[gnss]\nslip_prob = 2\n')
    with pytest.raises(ScenarioError, match="slip_prob"):
        load_scenario(p)
