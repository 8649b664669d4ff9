"""RINEX 3.05 observation writer (gnss/rinex_obs_writer.py, issue 20): a round trip through
the project's own reader to the file's precision, time tags = the receiver's, the
simulated file through ``deepnav spp`` with the real broadcast orbits of the simulated
day, and ``deepnav simulate`` writing gnss.rnx when the phase is on."""
from __future__ import annotations

import dataclasses
import datetime as _dt
import os
from pathlib import Path

import numpy as np
import pytest

from deepnav import pipeline as P
from deepnav.constants import C_LIGHT, F_B1I, F_L1
from deepnav.gnss.observables import GnssErrorConfig, ReceiverTrack, simulate_observables
from deepnav.gnss.rinex_obs import read_rinex_obs
from deepnav.gnss.rinex_obs_writer import observation_data, write_rinex_obs
from deepnav.scenarios.config import load_scenario
from deepnav.time import GpsTime

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(os.environ.get("DEEPNAV_SHARED_DATA", ROOT.parent / "shared" / "data"))
BRDC = DATA / "orbits-2010-07-01" / "brdc1820.10n"
CREATED = _dt.datetime(2024, 1, 2, 3, 4, 5)
# time tags: written to 0.1 us (F11.7), read to the microsecond (datetime)
TAG_TOL = 0.05e-6 + 0.5e-6 + 1e-9


@pytest.fixture(scope="module")
def walk_table():
    sc = load_scenario("walk")
    t0 = GpsTime.from_datetime(sc.gnss.start, "gpst")
    cfg = dataclasses.replace(sc.gnss.errors, carrier_phase=True, slip_prob=0.01, slip_flag_fraction=0.5,
                              half_cycle_epochs=2)
    return simulate_observables(ReceiverTrack.from_truth(P.make_truth(sc)), P.make_nav(sc, t0), t0, cfg,
                                np.random.default_rng(5), rate_hz=5.0)


def _same(back, mem, tol):
    assert back.sats == mem.sats and back.n_epochs == mem.n_epochs
    assert back.obs_types == mem.obs_types and back.time_system == "GPS"
    assert np.array_equal(back.week, mem.week)
    assert np.abs(back.sow - mem.sow).max() <= TAG_TOL
    for c in mem.obs:
        a, b = back.obs[c], mem.obs[c]
        assert np.array_equal(np.isnan(a), np.isnan(b)), c
        assert np.nanmax(np.abs(a - b)) <= tol, (c, np.nanmax(np.abs(a - b)))     # F14.3
        assert np.array_equal(back.lli[c], mem.lli[c]) and np.array_equal(back.ssi[c], mem.ssi[c]), c


def test_round_trip_through_the_reader(walk_table, tmp_path):
    """Written, read back: the same satellites, epochs, codes, values to 0.5e-3 (F14.3),
    LLI and SSI digits; the time tags are t0 + t_rx_clock_s (the receiver's, GPST); the
    phase is adr_m / lambda, the Doppler -prr_m_s / lambda."""
    tb = walk_table
    p = tmp_path / "sim.rnx"
    write_rinex_obs(tb, p, created=CREATED)
    back, mem = read_rinex_obs(p), observation_data(tb)
    _same(back, mem, 0.5e-3 + 1e-6)
    assert back.interval_s == pytest.approx(0.2) and back.marker == "SIM"
    k, first = np.unique(tb["k"], return_index=True)
    tags = tb.t0.sow + tb["t_rx_clock_s"][first]
    assert np.abs(back.sow - tags).max() <= TAG_TOL
    assert np.abs(tb["t_rx_clock_s"] - tb["t_s"]).max() > 1e-5           # the clock is in the tags
    j, e = back.sats.index(tb["sat"][0]), 0
    lam = C_LIGHT / F_L1
    assert back.obs["L1C"][e, j] == pytest.approx(tb["adr_m"][0] / lam, abs=1e-3)
    assert back.obs["D1C"][e, j] == pytest.approx(-tb["prr_m_s"][0] / lam, abs=1e-3)
    assert back.obs["C1C"][e, j] == pytest.approx(tb["pr_m"][0], abs=1e-3)
    ll = back.lli["L1C"]
    assert (ll[0][np.isfinite(back.obs["L1C"][0])] == 1).all()          # first epoch of every pass
    assert ((ll & 2) == 2).sum() > 0 and ((ll & 1) == 1).sum() > ll.shape[1]
    assert (back.lli["C1C"] == -1).all()
    text = p.read_text().splitlines()
    assert text[0].startswith("     3.05           OBSERVATION DATA    G")
    assert any(ln.startswith("G L1C") and ln.endswith("SYS / PHASE SHIFT") for ln in text)
    assert any("20240102 030405 UTC" in ln for ln in text[:3])


def test_without_phase_and_mixed_systems(tmp_path):
    """A phase-less table writes C, D, S only; GPS + BeiDou: C1C.. and C2I.. (B1I), the
    Doppler of a BeiDou row in its own wavelength."""
    sc = load_scenario("walk")
    t0 = GpsTime.from_datetime(sc.gnss.start, "gpst")
    tr = ReceiverTrack.from_truth(P.make_truth(sc))
    from deepnav.gnss.constellation import default_constellation
    nav = default_constellation(t0.week, t0.sow, systems="GC")
    for phase in (False, True):
        cfg = dataclasses.replace(GnssErrorConfig.paper(), carrier_phase=phase)
        tb = simulate_observables(tr, nav, t0, cfg, np.random.default_rng(1), rate_hz=1.0,
                                  sats=[s for s in nav.satellites() if s[0] in "GC"])
        p = tmp_path / f"m{phase}.rnx"
        write_rinex_obs(tb, p, created=CREATED)
        back, mem = read_rinex_obs(p), observation_data(tb)
        _same(back, mem, 0.5e-3 + 1e-6)
        want = {"G": ("C1C", "L1C", "D1C", "S1C"), "C": ("C2I", "L2I", "D2I", "S2I")}
        if not phase:
            want = {s: (c[0], c[2], c[3]) for s, c in want.items()}
        assert back.obs_types == want
        m = np.flatnonzero(np.char.startswith(tb["sat"].astype(str), "C"))[0]
        e = int(np.searchsorted(np.unique(tb["k"]), tb["k"][m]))
        assert back.obs["D2I"][e, back.sats.index(tb["sat"][m])] == pytest.approx(
            -tb["prr_m_s"][m] * F_B1I / C_LIGHT, abs=1e-3)
        assert p.read_text().splitlines()[0][40] == "M"


def test_refuses_what_rinex_cannot_hold(walk_table, tmp_path):
    cols = dict(walk_table.columns)
    cols["pr_m"] = cols["pr_m"].copy()
    cols["pr_m"][3] = 2e10
    with pytest.raises(ValueError, match="F14.3"):
        write_rinex_obs(dataclasses.replace(walk_table, columns=cols), tmp_path / "x.rnx")
    assert not (tmp_path / "x.rnx").exists()


@pytest.mark.filterwarnings("ignore::deepnav.gnss.errors.EphemerisScreeningWarning")    # G01's bad record
def test_simulated_file_through_spp(tmp_path):
    """The walk simulated on the real broadcast orbits of its day (brdc1820.10n, ionosphere
    and troposphere in the truth), written as RINEX and solved by ``deepnav spp`` with the
    same navigation file: every epoch solved, 3-D error 0.8 m median, 2.5 m max (0.5 m
    1-sigma pseudorange noise; the receiver's atmosphere models are the truth's), the
    solution's clock the simulated receiver clock."""
    if not BRDC.exists():
        pytest.skip(f"shared real data not available: {BRDC}")
    from deepnav.cli.spp import run_spp
    p = tmp_path / "s.toml"
    p.write_text(f'extends = "walk"\n[gnss]\nsource = "{BRDC}"\n'
                 'iono = true\ntropo = true\nrate = "1 Hz"\ncarrier_phase = true\npr_sigma = "0.5 m"\n')
    sc = load_scenario(p)
    sim = P.simulate(sc, 3)
    write_rinex_obs(sim.obs, tmp_path / "gnss.rnx")
    run_spp(tmp_path / "gnss.rnx", BRDC, tmp_path / "spp", plots=False, systems="G")
    import pyarrow.parquet as pq
    tab = pq.read_table(tmp_path / "spp" / "spp.parquet")
    sol = {c: tab.column(c).to_numpy() for c in ("sow_s", "x_m", "y_m", "z_m", "n_used", "clk_m")}
    assert len(sol["sow_s"]) == len(np.unique(sim.obs["k"])) and sol["n_used"].min() >= 5
    t = np.round((sol["sow_s"] - sim.t0.sow) * 100).astype(int)     # truth at 100 Hz
    r_e = sim.truth.ecef()[0][t]
    err = np.linalg.norm(np.stack([sol["x_m"], sol["y_m"], sol["z_m"]], 1) - r_e, axis=1)
    assert np.median(err) < 1.5 and err.max() < 5.0, (np.median(err), err.max())    # 0.78 m, 2.5 m
    _, first = np.unique(sim.obs["k"], return_index=True)
    clk = C_LIGHT * sim.obs["rx_clk_s"][first]
    assert np.median(np.abs(sol["clk_m"] - clk)) < 1.5


def test_deepnav_simulate_writes_gnss_rnx(tmp_path):
    """``deepnav simulate`` with [gnss] carrier_phase = true writes gnss.rnx beside
    gnss.parquet, the same measurements (the reader gives the table's content); without
    the key no gnss.rnx."""
    import pyarrow.parquet as pq
    from typer.testing import CliRunner

    from deepnav.cli.main import app
    p = tmp_path / "s.toml"
    base = 'extends = "walk"\n[gnss]\nrate = "1 Hz"\n'
    p.write_text(base + "carrier_phase = true\nslip_prob = 0.01\n")
    r = CliRunner().invoke(app, ["simulate", str(p), "-o", str(tmp_path / "on")])
    assert r.exit_code == 0, r.stdout
    back = read_rinex_obs(tmp_path / "on" / "gnss.rnx")
    tab = pq.read_table(tmp_path / "on" / "gnss.parquet")
    assert {"adr_m", "adr_sigma_m", "lli", "slip_cycles"} <= set(tab.column_names)
    assert tab.schema.metadata[b"unit.slip_cycles"] == b"cycles"
    assert back.marker == "walk" and np.isfinite(back.obs["L1C"]).sum() == tab.num_rows
    adr = np.sort(tab.column("adr_m").to_numpy() * F_L1 / C_LIGHT)
    assert np.allclose(np.sort(back.obs["L1C"][np.isfinite(back.obs["L1C"])]), adr, atol=1e-3, rtol=0)
    p.write_text(base)
    r = CliRunner().invoke(app, ["simulate", str(p), "-o", str(tmp_path / "off")])
    assert r.exit_code == 0 and not (tmp_path / "off" / "gnss.rnx").exists()
