"""Hatch carrier smoothing (deepnav.gnss.smoothing) and its use in the SPP.

Independent checks: closed forms of the filter (steady-state noise ``sigma /
sqrt(2N - 1)`` of an exponential filter of weight 1/N; the single-frequency divergence
``-2 dI/dt (N - 1) dt`` of a ramp), restarts by construction, and the 0759 station with
CODE's P1-C1 values of the time (not fitted to these data).
"""
from __future__ import annotations

import numpy as np
import pytest

from deepnav.gnss.smoothing import hatch_smooth


def _arc(E=600, S=300, sigma=1.0, seed=3):
    rng = np.random.default_rng(seed)
    t = 30.0 * np.arange(E)
    r = 2.2e7 + 600.0 * np.sin(2 * np.pi * t[:, None] / 4.0e4 + rng.uniform(0, 6, S))
    code = r + sigma * rng.standard_normal((E, S))
    phase = r + rng.uniform(-1e3, 1e3, S)          # an ambiguity per arc
    return t, r, code, phase


def test_steady_state_noise_is_sigma_over_sqrt_2n_minus_1():
    t, r, code, phase = _arc()
    for N in (5, 20):
        ps, n = hatch_smooth(t, code, phase, N)
        err = (ps - r)[3 * N:]
        assert np.all(n[N:] == N)
        expect = 1.0 / np.sqrt(2 * N - 1)
        assert np.std(err) == pytest.approx(expect, rel=0.05)
        assert abs(np.mean(err)) < 0.01


def test_single_frequency_divergence_closed_form():
    """Code + I, phase - I, I a ramp of slope s: the smoothed code lags the code-minus-
    phase ramp 2 s t by (N - 1) dt, an error of -2 s (N - 1) dt."""
    E, N, dt, s = 400, 20, 30.0, 1e-3                  # 1 mm/s ionosphere rate
    t = dt * np.arange(E)
    r = np.full((E, 1), 2.1e7)
    iono = (5.0 + s * t)[:, None]
    ps, _ = hatch_smooth(t, r + iono, r - iono + 123.0, N)
    err = ps - (r + iono)
    assert err[-1, 0] == pytest.approx(-2 * s * (N - 1) * dt, rel=1e-6)


def test_restarts():
    t, r, code, phase = _arc(E=50, S=4, sigma=0.5)
    slip = np.zeros(code.shape, bool)
    slip[20, 0] = True                                  # receiver loss-of-lock flag
    phase[30:, 1] += 0.1903                             # one L1 cycle ... seen by GF only
    gf = np.zeros(code.shape)
    gf[30:, 1] += 0.1903
    phase[10, 2] = np.nan                               # phase missing at one epoch
    t = t.copy()
    t[40:] += 600.0                                     # a 10-min gap
    ps, n = hatch_smooth(t, code, phase, 10, slip=slip, gf=gf, gf_jump_m=0.1)
    assert n[20, 0] == 1 and ps[20, 0] == code[20, 0] and n[21, 0] == 2
    assert n[30, 1] == 1 and ps[30, 1] == code[30, 1]
    assert n[10, 2] == 1 and ps[10, 2] == code[10, 2] and n[11, 2] == 1
    assert np.all(n[40] == 1) and np.array_equal(ps[40], code[40])
    assert n[19, 3] == 10                               # an undisturbed arc keeps N
    with pytest.raises(ValueError, match="n_max"):
        hatch_smooth(t, code, phase, 0)


def test_station_0759_ionosphere_free_with_dcb_and_smoothing(tmp_path):
    """IF SPP of 0759 with CODE's Dec-2004 P1-C1 values (tests/gnss/test_dcb.py) and 20
    epochs of Hatch smoothing: measured 1.26 m 3-D rms (unsmoothed 2.03 m; without the
    table smoothing leaves the +2.5 m up bias: it is no noise)."""
    from deepnav.earth import dcm_en_enu, ecef_to_geodetic
    from deepnav.gnss.dcb import read_code_dcb
    from deepnav.gnss.spp import SppConfig, solve_spp_obs

    from .test_dcb import HEAD, P1C1_2004_12, _station
    obs, nav = _station()
    f = tmp_path / "P1C10504.DCB"
    f.write_text(HEAD + "".join(f"{s:<26}{v:9.3f}{0.01:12.3f}\n" for s, v in P1C1_2004_12.items()))
    tab = read_code_dcb(f)
    r0 = np.asarray(obs.approx_pos_e, float)
    lat, lon, _ = ecef_to_geodetic(r0)

    def err(dcb, n):
        s = solve_spp_obs(obs, nav, SppConfig(iono_free=True, smooth_epochs=n), dcb=dcb)
        e = (s.r_e[s.valid] - r0) @ dcm_en_enu(lat, lon)
        return float(np.sqrt(np.mean(np.sum(e * e, 1)))), e.mean(0), s
    rms, mean, sol = err(tab, 20)
    assert sol.meta["smoothing"]["dual_cells"] > 900
    assert rms < 1.5
    rms_raw, _, _ = err(tab, 0)
    assert rms < rms_raw - 0.5
    _, mean_nodcb, _ = err(None, 20)
    assert mean_nodcb[2] > 2.0


def test_cli_spp_smooth_option(tmp_path):
    """``deepnav spp --smooth N``: the summary names the smoothing, the solution equals the
    library's ``SppConfig(smooth_epochs=N)``; a negative N or ``--freq single`` with
    smoothing is one ``error:`` line, exit 2, nothing written."""
    import pyarrow.parquet as pq
    from typer.testing import CliRunner

    from deepnav.cli.spp import app
    from deepnav.gnss.spp import SppConfig, solve_spp_obs

    from ..conftest import data_path
    from .test_dcb import _station
    d = data_path("station-0759-2005-04-02")
    args = [str(d / "07590920.05o"), str(d / "07590920.05n"), "--systems", "G", "--no-plots"]
    out = tmp_path / "out"
    r = CliRunner().invoke(app, args + ["-o", str(out), "--smooth", "20"])
    assert r.exit_code == 0, r.output
    assert any(x.startswith("carrier smoothing: 20 epochs,") for x in r.output.splitlines())
    obs, nav = _station()
    lib = solve_spp_obs(obs, nav, SppConfig(iono_free=True, smooth_epochs=20))
    t = pq.read_table(out / "spp.parquet")
    np.testing.assert_allclose(t.column("x_m").to_numpy(), lib.r_e[:, 0], atol=1e-6)
    for extra, what in ((["--smooth", "-3"], "--smooth"), (["--smooth", "5", "--freq", "single"],
                                                             "--freq auto")):
        o = tmp_path / f"bad{len(extra)}"
        r = CliRunner().invoke(app, args + ["-o", str(o)] + extra)
        assert r.exit_code == 2
        err = [x for x in r.output.splitlines() if x.startswith("error:")]
        assert len(err) == 1 and what in err[0], r.output
        assert not o.exists()
