"""SPP: real station against its surveyed position, Jacobians of the pseudorange and
rate models, simulated errors consistent with the weights (NEES), RAIM excludes a
100 m step fault, and the ``deepnav spp`` command."""
from __future__ import annotations

import datetime as dt
import os
from pathlib import Path

import numpy as np
import pytest

from deepnav.constants import C_LIGHT, DEG
from deepnav.earth import dcm_en_enu, ecef_to_geodetic
from deepnav.frames import LaunchFrame
from deepnav.gnss.constellation import default_constellation
from deepnav.gnss.observables import GnssErrorConfig, ReceiverTrack, simulate_observables
from deepnav.gnss.rxclock import ReceiverClockConfig
from deepnav.gnss.spp import (
    RAIM_EXCLUDED,
    RAIM_OK,
    SppConfig,
    dops,
    epochs_from_table,
    pseudorange_model,
    range_rate_model,
    solve_spp,
    solve_spp_obs,
)
from deepnav.gnss.visibility import VisibilityConfig
from deepnav.time import GpsTime

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(os.environ.get("DEEPNAV_SHARED_DATA", ROOT.parent / "shared" / "data"))
STATION = DATA / "station-0759-2005-04-02"
R_REF = np.array([-3976219.5082, 3382372.5671, 3652512.9849])
T0 = GpsTime.from_datetime(dt.datetime(2005, 4, 2, 0, 0, 0))


def need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"shared real data not available: {path}")
    return path


def _station():
    from deepnav.gnss.rinex_nav import read_rinex_nav
    from deepnav.gnss.rinex_obs import read_rinex_obs
    return (read_rinex_obs(need(STATION / "07590920.05o")),
            read_rinex_nav(need(STATION / "07590920.05n")))


def _enu(r):
    lat, lon, _ = ecef_to_geodetic(R_REF)
    return (r - R_REF) @ dcm_en_enu(lat, lon)


# ----------------------------------------------------------------------- real data
def test_station_spp_against_header_position():
    obs, nav = _station()
    sol = solve_spp_obs(obs, nav)
    assert sol.valid.all()
    e = _enu(sol.r_e)
    rms3d = float(np.sqrt(np.mean(np.sum(e * e, axis=1))))
    print(f"\nstation 0759 SPP: 3-D rms {rms3d:.3f} m, mean ENU {np.mean(e, axis=0).round(3)}")
    assert rms3d < 2.0
    assert np.all(np.abs(e[:, 2]) < 4.0) and np.all(np.hypot(e[:, 0], e[:, 1]) < 2.5)
    assert np.all(sol.raim == RAIM_OK)
    assert 1.0 < np.nanmean(sol.pdop) < 4.0
    # the corrections matter and have the right sign: without them it is clearly worse
    for cfg in (SppConfig(iono=False), SppConfig(tropo=False), SppConfig(use_tgd=False, sagnac=False)):
        e2 = _enu(solve_spp_obs(obs, nav, cfg).r_e)
        assert np.sqrt(np.mean(np.sum(e2 * e2, axis=1))) > rms3d + 0.3


# ----------------------------------------------------------------------- Jacobians
def test_pseudorange_jacobian_numerical():
    rng = np.random.default_rng(3)
    rs = rng.normal(size=(7, 3))
    rs = 26.56e6 * rs / np.linalg.norm(rs, axis=1, keepdims=True)
    corr = rng.normal(size=7) * 100.0
    for sagnac in (True, False):
        x = np.r_[R_REF + rng.normal(size=3) * 100.0, 1234.5]
        p0, H, u = pseudorange_model(x, rs, corr, sagnac)
        np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1.0)
        Hn = np.empty_like(H)
        for k in range(4):
            d = np.zeros(4)
            d[k] = 0.5
            Hn[:, k] = (pseudorange_model(x + d, rs, corr, sagnac)[0]
                        - pseudorange_model(x - d, rs, corr, sagnac)[0]) / 1.0
        np.testing.assert_allclose(H, Hn, atol=1e-7)
        dx = np.array([3.0, -2.0, 5.0, 7.0])
        lin = p0 + H @ dx
        assert np.max(np.abs(pseudorange_model(x + dx, rs, corr, sagnac)[0] - lin)) < 1e-5


def test_range_rate_jacobian_numerical():
    rng = np.random.default_rng(4)
    rs = rng.normal(size=(6, 3))
    rs = 26.56e6 * rs / np.linalg.norm(rs, axis=1, keepdims=True)
    vs = rng.normal(size=(6, 3)) * 3000.0
    drift = rng.normal(size=6) * 0.01
    for sagnac in (True, False):
        y = np.array([10.0, -250.0, 30.0, 55.0])
        p0, H = range_rate_model(y, R_REF, rs, vs, drift, sagnac)
        Hn = np.empty_like(H)
        for k in range(4):
            d = np.zeros(4)
            d[k] = 0.1
            Hn[:, k] = (range_rate_model(y + d, R_REF, rs, vs, drift, sagnac)[0]
                        - range_rate_model(y - d, R_REF, rs, vs, drift, sagnac)[0]) / 0.2
        np.testing.assert_allclose(H, Hn, atol=1e-9)
    # the Sagnac rate term is not negligible for a moving receiver (mm/s)
    a = range_rate_model(y, R_REF, rs, vs, drift, True)[0]
    b = range_rate_model(y, R_REF, rs, vs, drift, False)[0]
    assert np.max(np.abs(a - b)) > 1e-3


def test_dops_of_a_known_geometry():
    # four satellites: zenith and three at 0 deg elevation 120 deg apart (local ENU)
    lat, lon, _ = ecef_to_geodetic(R_REF)
    C = dcm_en_enu(lat, lon)
    dirs = np.array([[0, 0, 1], [1, 0, 0], [-0.5, np.sqrt(3) / 2, 0], [-0.5, -np.sqrt(3) / 2, 0]])
    u = dirs @ C.T
    H = np.c_[-u, np.ones(4)]
    g, p, h, v, t = dops(H, R_REF)
    # analytic: horizontal normal block 3/2 I -> HDOP^2 = 4/3; vertical/clock block
    # [[1, -1], [-1, 4]] -> inverse [[4, 1], [1, 1]] / 3 -> VDOP^2 = 4/3, TDOP^2 = 1/3
    Hl = np.c_[-dirs, np.ones(4)]
    Q = np.linalg.inv(Hl.T @ Hl)
    assert h == pytest.approx(np.sqrt(Q[0, 0] + Q[1, 1]))
    assert h == pytest.approx(np.sqrt(4.0 / 3.0))
    assert v == pytest.approx(np.sqrt(4.0 / 3.0)) and t == pytest.approx(np.sqrt(1.0 / 3.0))
    assert v == pytest.approx(np.sqrt(Q[2, 2])) and t == pytest.approx(np.sqrt(Q[3, 3]))
    assert g == pytest.approx(np.sqrt(np.trace(Q)))
    assert p == pytest.approx(np.sqrt(h * h + v * v))


# ----------------------------------------------------------------------- simulation
SIG = 10.0 / 3.0


@pytest.fixture(scope="module")
def sim():
    nav = default_constellation(T0.week, T0.sow, systems="G")
    lat, lon, h = ecef_to_geodetic(R_REF)
    frame = LaunchFrame(float(lat), float(lon), float(h), 0.0)
    t = np.arange(0.0, 600.0 + 1e-9, 1.0)
    track = ReceiverTrack.static_ecef(frame, t, R_REF)
    cfg = GnssErrorConfig(iono=False, clock=ReceiverClockConfig(bias0_s=2e-4, drift0=3e-8))
    tb = simulate_observables(track, nav, T0, cfg, np.random.default_rng(2024), rate_hz=1.0,
                              vis=VisibilityConfig(el_mask=10 * DEG))
    week0, sow, sats, pr, prr, k = epochs_from_table(tb)
    # iono=False: the simulation has no ionosphere (with iono=True and no broadcast
    # model the SPP would carry an inflated ionospheric sigma, by design)
    scfg = SppConfig(sigma_a_m=SIG, sigma_b_m=0.0, sigma_eph_m=0.0, iono_k=0.0, tropo_k=0.0,
                     prr_sigma_m_s=0.1, el_mask=5 * DEG, iono=False)
    return nav, tb, (week0, sow, sats, pr, prr), scfg


def _nees(err, cov):
    return np.einsum("ni,nij,nj->n", err, np.linalg.inv(cov), err)


def test_simulated_errors_consistent_with_dop_and_sigma(sim):
    nav, tb, (week0, sow, sats, pr, prr), scfg = sim
    sol = solve_spp(week0, sow, sats, pr, nav, scfg, prr=prr)
    assert sol.valid.all() and np.min(sol.n_used) >= 6
    err = sol.r_e - R_REF
    n = len(err)
    nees = _nees(err, sol.cov_x[:, :3, :3])
    # mean of chi2(3) over 601 independent epochs: 3 +- 0.1 (1 sigma)
    assert 2.6 < np.mean(nees) < 3.4
    # equivalently the 3-D rms error ~ sigma * rms(PDOP)
    ratio = np.sqrt(np.mean(np.sum(err ** 2, 1))) / (SIG * np.sqrt(np.mean(sol.pdop ** 2)))
    assert 0.85 < ratio < 1.15
    # clock: the estimate follows the simulated receiver clock
    truth_clk = C_LIGHT * tb["rx_clk_s"][np.unique(tb["k"], return_index=True)[1]]
    assert np.sqrt(np.mean((sol.clk_m - truth_clk) ** 2)) < 4 * SIG * np.mean(sol.tdop)
    # velocity and drift from the rates
    nees_v = _nees(sol.v_e, sol.cov_v[:, :3, :3])
    assert 2.6 < np.mean(nees_v) < 3.4
    truth_drift = C_LIGHT * tb["rx_clk_drift"][np.unique(tb["k"], return_index=True)[1]]
    assert np.sqrt(np.mean((sol.clk_drift_m_s - truth_drift) ** 2)) < 0.5
    # RAIM: false alarms near p_fa
    assert np.mean(sol.raim != RAIM_OK) < 0.01
    assert n == 601


def test_raim_excludes_a_100m_step(sim):
    nav, tb, (week0, sow, sats, pr, prr), scfg = sim
    pr = pr.copy()
    j = int(np.argmax(np.sum(np.isfinite(pr), axis=0)))
    pr[300:, j] += 100.0
    sol = solve_spp(week0, sow, sats, pr, nav, scfg)
    faulty = np.isfinite(pr[300:, j])
    assert np.mean(sol.excluded[:300, j]) < 0.01          # before the fault: rare false exclusion
    assert np.mean(sol.excluded[300:, j][faulty]) > 0.99
    assert np.mean(sol.raim[300:][faulty] == RAIM_EXCLUDED) > 0.99
    assert np.mean(sol.excluded[300:][:, np.arange(len(sats)) != j]) < 0.01   # the right one
    err = np.linalg.norm(sol.r_e[300:] - R_REF, axis=1)
    assert np.max(err) < 30.0
    # without RAIM the fault drags the solution
    sol2 = solve_spp(week0, sow, sats, pr, nav, SppConfig(**{**scfg.__dict__, "raim": False}))
    assert np.mean(np.linalg.norm(sol2.r_e[300:] - R_REF, axis=1)) > np.mean(err) + 10.0


# ----------------------------------------------------------------------- CLI
def test_cli_spp_writes_outputs(tmp_path):
    need(STATION / "07590920.05o")
    import pyarrow.parquet as pq
    from typer.testing import CliRunner

    from deepnav.cli.spp import app
    out = tmp_path / "out"
    r = CliRunner().invoke(app, [str(STATION / "07590920.05o"), str(STATION / "07590920.05n"),
                                 "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert "3-D rms" in r.output
    assert sorted(p.name for p in out.iterdir() if p.name != ".deepnav-output") == ["dop.svg", "residuals.csv", "skyplot.svg",
                                                     "spp.parquet", "spp.pos"]
    t = pq.read_table(out / "spp.parquet")
    assert t.num_rows == 120 and "pdop" in t.column_names
    import xml.etree.ElementTree as ET
    for name, kind in (("skyplot.svg", "path"), ("dop.svg", "path")):      # well-formed SVG with tracks
        root = ET.parse(out / name).getroot()
        assert root.tag.endswith("svg")
        assert len([e for e in root.iter() if e.tag.endswith(kind) and e.get("d")]) >= 5
    assert [p.name for p in tmp_path.iterdir()] == ["out"]      # no temporaries left
    # the .pos file holds the same solutions (RTKLIB format, read back by our reader)
    from deepnav.io.reference import read_rtklib_pos
    ref = read_rtklib_pos(out / "spp.pos")
    xyz = np.c_[t.column("x_m").to_numpy(), t.column("y_m").to_numpy(), t.column("z_m").to_numpy()]
    np.testing.assert_allclose(ref.r_e, xyz, atol=2e-3)
    np.testing.assert_array_equal(ref.extra["Q"], 5)
    np.testing.assert_array_equal(ref.extra["ns"], t.column("n_used").to_numpy())
    # the default frequency policy on this C1/P2 station: single frequency, and it says why
    assert "frequency: single (auto: two frequencies observed, but without a DCB table" in r.output
    assert "ionosphere G: GPS Klobuchar" in r.output


def test_cli_spp_bad_input_exit_2_nothing_written(tmp_path):
    from typer.testing import CliRunner

    from deepnav.cli.spp import app
    bad = tmp_path / "bad.05o"
    bad.write_text(f"{'     2.10           OBSERVATION DATA    G (GPS)':<60}RINEX VERSION / TYPE\n"
                   f"{'     4    L1    C1':<60}# / TYPES OF OBSERV\n"
                   f"{'':<60}END OF HEADER\n")
    nav = tmp_path / "nav.05n"
    nav.write_text("x\n")
    out = tmp_path / "out"
    r = CliRunner().invoke(app, [str(bad), str(nav), "-o", str(out)])
    assert r.exit_code == 2
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: bad.05o, line 2, field '# / TYPES OF OBSERV'")
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.05o", "nav.05n"]
    r = CliRunner().invoke(app, [str(tmp_path / "missing.o"), str(nav), "-o", str(out)])
    assert r.exit_code == 2 and "missing.o" in r.output and not out.exists()
