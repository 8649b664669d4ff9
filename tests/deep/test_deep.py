"""Deep-coupling engine: geometry, signal truth, closed loop, vector tracking, federated algebra."""
from __future__ import annotations

import json

import numpy as np
import pytest

from deepnav import deep
from deepnav.constants import C_LIGHT
from deepnav.gnss.observables import SatelliteCache, predict_epoch_l
from deepnav.gnss.rxclock import TCXO
from deepnav.scenarios.config import load_scenario
from deepnav.tracking.channel import (
    LoopConfig,
    aiding_from_range,
    init_state_from_truth,
    run_channels,
    truth_from_range,
)
from deepnav.tracking.vector import FastBank


@pytest.fixture(scope="module")
def sc():
    return load_scenario("paper")


@pytest.fixture(scope="module")
def sim12(sc):
    return deep.simulate_deep(sc, 1, t_end=12.0)


def test_inertial_cache_matches_predict_epoch_l(sim12):
    sim = sim12
    tb = sim.table
    fr = sim.truth.frame
    ref_cache = SatelliteCache(sim.nav, tb.sats, sim.t0, 0.0, 12.0)
    cache = deep.InertialSatCache(sim.nav, tb.sats, sim.t0, fr, 0.0, 12.0)
    for k in (0, 1001, 2000):
        t = sim.truth.t[k]
        r, v, a = sim.truth.r_l[k], sim.truth.v_l[k], sim.truth.a_l[k]
        ref = predict_epoch_l(ref_cache, fr, t, r, v, a)
        g = cache.geometry(t, r, v, a)
        assert np.max(np.abs(g["rho"] - ref.range_m)) < 1e-3
        assert np.max(np.abs(g["rr"] - ref.range_rate)) < 1e-4
        assert np.max(np.abs(g["acc"] - ref.range_accel)) < 1e-3
        assert np.max(np.abs(g["r_s"] - ref.r_sat)) < 1e-3
        # compiled version from a filter-like state vector (q_lb scalar first, v, r)
        from deepnav.attitude import dcm_to_quat
        nav_s = np.zeros(51)
        nav_s[0:4] = dcm_to_quat(sim.truth.C_lb[k])
        nav_s[4:7], nav_s[7:10] = v, r
        f_b = sim.truth.f_b[k]
        g2 = cache.geometry_from_nav(t, nav_s, f_b * 0.005, 0.005)
        assert np.max(np.abs(g2["rho"] - ref.range_m)) < 1e-3
        assert np.max(np.abs(g2["rr"] - ref.range_rate)) < 1e-4
        assert np.max(np.abs(g2["acc"] - ref.range_accel)) < 2e-2     # a from f_b + g(r)
        assert np.max(np.abs(g2["clk"] - g["clk"])) < 1e-12


def test_signal_table_is_geometry_plus_clocks(sim12):
    tb = sim12.table
    ob = tb.obs
    S_all = len(np.unique(ob["sat"]))
    E = tb.n_epochs
    rng_ = np.asarray(ob["range_m"]).reshape(E, S_all)
    clk = np.asarray(ob["rx_clk_s"]).reshape(E, S_all)
    sclk = np.asarray(ob["sat_clk_s"]).reshape(E, S_all)
    keep = np.isin(np.sort(np.unique(ob["sat"])), tb.sats)
    expect = rng_[:, keep] + C_LIGHT * (clk[:, keep] - sclk[:, keep])
    assert np.max(np.abs(tb.pr_code - expect)) < 1e-6          # paper scenario: no atmosphere
    assert np.all(np.abs(tb.bits) == 1.0)
    assert tb.visible[0].sum() >= 4


def test_fastbank_equals_run_channels():
    cfg = LoopConfig(T=1e-3, carrier_aiding=True, pll_bn_hz=3.0)
    nch, K = 3, 10
    t = np.arange(K + 1) * 1e-3
    rho = 2.1e7 + (-300.0 + np.arange(nch))[None, :] * t[:, None] + 5.0 * t[:, None] ** 2
    tr = truth_from_range(rho, 42.0, 1e-3)
    ad = aiding_from_range(rho, np.broadcast_to(-300.0 + np.arange(nch), (K, nch)), np.full((K, nch), 10.0), 1e-3)
    S1 = init_state_from_truth(cfg, tr, aiding=ad)
    S2 = S1.copy()
    o1 = run_channels(tr, S1, cfg, np.random.default_rng(4), ad)
    o2 = FastBank([cfg] * nch, S2, np.random.default_rng(4)).step(tr, ad)
    assert np.array_equal(o1.pr_m[0], o2.pr_m)
    assert np.array_equal(o1.prr_m_s[0], o2.prr_m_s)
    assert np.allclose(o1.pr_sigma_m[0], o2.pr_sigma_m, rtol=2e-3)
    assert np.array_equal(S1, S2)


def test_aided_closed_loop_short(sim12):
    r = deep.run_deep(sim12, deep.DeepConfig(mode="aided"), seed=5)
    assert r.lock_kept and r.n_reacq == 0 and r.n_slips == 0
    u = r.used[:-1]
    pe = r.pr_err_m[:-1][u].astype(float)
    qe = r.prr_err_m_s[:-1][u].astype(float)
    assert u[-300:].mean() > 0.9
    assert np.sqrt(np.mean(pe ** 2)) < 2.0          # tracking-loop pseudorange, m
    assert np.sqrt(np.mean(qe ** 2)) < 0.1          # carrier-NCO rate, m/s
    e = r.errors
    assert np.linalg.norm(e["pos"][-1]) < 2.0
    assert np.linalg.norm(e["vel"][-1]) < 0.05
    assert abs(e["clock"][-1, 1]) < 0.05            # clock drift, m/s


def test_vector_mode_measurements_white_and_consistent(sim12):
    r = deep.run_deep(sim12, deep.DeepConfig(mode="vector"), seed=6)
    assert r.lock_kept
    u = r.used[:-1]
    pe = np.where(u, r.pr_err_m[:-1], np.nan).astype(float)
    # unbiased on average, and nearly white: lag-1 correlation small (scalar DLL: ~1)
    assert abs(np.nanmean(pe)) < 1.0
    x = pe[400:] - np.nanmean(pe[400:], axis=0)
    c1 = np.nanmean(x[1:] * x[:-1]) / np.nanmean(x * x)
    assert c1 < 0.5
    ra = deep.run_deep(sim12, deep.DeepConfig(mode="aided"), seed=6)
    pa = np.where(ra.used[:-1], ra.pr_err_m[:-1], np.nan).astype(float)[400:]
    pa = pa - np.nanmean(pa, axis=0)
    ca = np.nanmean(pa[1:] * pa[:-1]) / np.nanmean(pa * pa)
    assert ca > 0.9


def test_vector_fll_closes_the_carrier_loop_through_the_filter(sim12):
    """Vector mode: no per-channel carrier loop; the NCO follows the filter's prediction
    (true frequency error small, no phase tracking) and the rate measurement is the NCO
    rate plus the FLL residual: unbiased, with the open-loop signature (lag-1 correlation
    -1/2 instead of the +1 of a loop-filtered rate)."""
    r = deep.run_deep(sim12, deep.DeepConfig(mode="vector"), seed=8)
    assert r.lock_kept
    assert np.nanmax(np.abs(r.df_hz[200:])) < 3.0                  # Hz, vs the 25 Hz FLL range
    assert np.all(np.isnan(r.dphi_cyc))                           # phase is not tracked
    u = r.used[:-1]
    q = np.where(u, r.prr_err_m_s[:-1], np.nan).astype(float)[300:]
    assert abs(np.nanmean(q)) < 0.02
    assert 0.05 < np.sqrt(np.nanmean(q ** 2)) < 0.5               # ~0.2 m/s per 10-ms window
    x = q - np.nanmean(q, axis=0)
    c1 = np.nanmean(x[1:] * x[:-1]) / np.nanmean(x * x)
    assert -0.65 < c1 < -0.3
    assert np.linalg.norm(r.errors["vel"][-1]) < 0.05


def test_vector_tracking_with_per_channel_federated_filter(sim12):
    """The full option of the issue: the filter closes code and carrier loops (vector),
    with one local filter per channel fused by information sharing in a master."""
    r = deep.run_deep(sim12, deep.DeepConfig(mode="vector", filter="federated", fed_groups=99,
                                             fusion_period_s=0.5), seed=9)
    assert r.lock_kept and r.stats["local_filters"] == r.stats["channels"]
    assert np.nanmax(np.abs(r.df_hz[200:])) < 3.0
    fr = r.filter_result
    j = np.searchsorted(fr.out_idx, 2000)                # t = 10 s, a fusion epoch
    assert np.all(np.abs(r.errors["pos"][j]) < 3 * fr.sigma[j, fr.layout.pos])
    assert np.all(np.abs(r.errors["vel"][j]) < 3 * fr.sigma[j, fr.layout.vel])


def test_g_sensitivity_shifts_every_range_by_the_integrated_clock_offset(sc, sim12):
    """Truth: y_g = Gamma . f_b / g0, x_g = int y_g dt; every pseudorange gains c x_g."""
    from deepnav.constants import G0
    gam = np.array([1e-9, -2e-10, 3e-10])
    s2 = deep.simulate_deep(sc, 1, t_end=12.0, g_sensitivity=gam)
    d = s2.table.pr_code - sim12.table.pr_code
    assert np.abs(d - d[:, :1]).max() < 1e-6                     # common to all satellites
    assert np.allclose(s2.table.pr_phase - sim12.table.pr_phase, d, atol=1e-6)
    tr = sim12.truth
    t = np.arange(s2.table.n_epochs) / s2.table.rate_hz
    y = tr.f_b @ gam / G0
    k = np.searchsorted(tr.t, t)
    x_ref = np.array([np.trapezoid(y[:kk + 1], tr.t[:kk + 1]) for kk in k])   # independent quadrature
    assert np.abs(d[:, 0] - C_LIGHT * x_ref).max() < 1e-6
    rd = np.asarray(s2.obs["rx_clk_drift"]) - np.asarray(sim12.obs["rx_clk_drift"])
    assert np.abs(rd).max() == pytest.approx(np.abs(y[tr.t <= t[-1]]).max(), rel=0.05)
    with pytest.raises(ValueError, match="g_sensitivity"):
        deep.simulate_deep(sc, 1, t_end=2.0, g_sensitivity=[1e-9, 0.0])


def test_g_sensitivity_breaks_narrow_aided_loop_not_vector(sc):
    """1e-9/g along the thrust axis: the staging at ~61 s swings the clock drift by ~2 m/s
    (11 Hz on every channel, unmodelled by the filter): the 3-Hz aided PLL loses the
    carrier, the vector FLL (no per-channel loop) keeps its errors in range."""
    sim = deep.simulate_deep(sc, 4, t_end=75.0, g_sensitivity=[1e-9, 0.0, 0.0])
    ra = deep.run_deep(sim, deep.DeepConfig(mode="aided", stop_on_loss=True, record=False), seed=2)
    rv = deep.run_deep(sim, deep.DeepConfig(mode="vector"), seed=2)
    assert not ra.lock_kept
    assert rv.lock_kept and np.nanmax(np.abs(rv.df_hz)) < 25.0
    sim0 = deep.simulate_deep(sc, 4, t_end=75.0, g_sensitivity=[1e-10, 0.0, 0.0])
    assert deep.run_deep(sim0, deep.DeepConfig(mode="aided", stop_on_loss=True, record=False), seed=2).lock_kept


def test_gsensitivity_study_and_figure(sc, tmp_path):
    from deepnav.plots import deep as pdp
    r, h = deep.gsensitivity_study(sc, n_seeds=1, gammas=(1e-9,), t_end=70.0, aided_grid=(3.0, 8.0))
    c = r["cases"]["1e-09"]
    assert not c["aided_kept"] and c["vector_kept"] and c["aided_lowest_bn_hz"] == 8.0
    assert 1.0 < c["clock_drift_swing_m_s"] < 3.0
    assert pdp.gsensitivity_figure(h, tmp_path / "g.png").exists()


def test_studies_pair_variants_on_the_same_simulation(sc):
    """SeedSequence.spawn advances the object: the studies draw every simulation from a
    fresh copy, so two variants of one seed see the same truth, IMU and signals; since
    pipeline.seed_streams copies the seed itself, the same object twice does too."""
    s = deep._seeds(23, 1)[0]
    a = deep.simulate_deep(sc, deep._fresh(s), t_end=3.0)
    b = deep.simulate_deep(sc, deep._fresh(s), t_end=3.0)
    assert np.array_equal(a.imu.dv_b, b.imu.dv_b) and np.array_equal(a.table.pr_code, b.table.pr_code)
    c = deep.simulate_deep(sc, s, t_end=3.0)
    d = deep.simulate_deep(sc, s, t_end=3.0)                 # the same object twice: the same
    assert s.n_children_spawned == 0
    assert np.array_equal(c.imu.dv_b, d.imu.dv_b) and np.array_equal(c.imu.dv_b, a.imu.dv_b)
    e = deep.simulate_deep(sc, deep._seeds(23, 2)[1], t_end=3.0)   # another seed differs
    assert not np.array_equal(e.imu.dv_b, a.imu.dv_b)


def test_variant_labels():
    assert deep.variant_config("aided-federated").filter == "federated"
    assert deep.variant_config("vector").mode == "vector"
    with pytest.raises(ValueError, match="variant"):
        deep.variant_config("aided-bogus")


def test_narrow_loop_fails_with_tcxo(sc):
    """The documented finding: the project's TCXO phase noise defeats a 3-Hz aided PLL."""
    sim = deep.simulate_deep(sc, 2, t_end=8.0, oscillator=TCXO)
    r = deep.run_deep(sim, deep.DeepConfig(mode="aided", stop_on_loss=True), seed=1)
    assert not r.lock_kept


def test_weak_signal_loses_lock(sim12):
    r = deep.run_deep(sim12, deep.DeepConfig(mode="aided", cn0_offset_db=-30.0, stop_on_loss=True), seed=1)
    assert not r.lock_kept
    r2 = deep.run_deep(sim12, deep.DeepConfig(mode="aided", js_db=60.0, stop_on_loss=True), seed=1)
    assert not r2.lock_kept


def test_federated_deep_loop_fused_every_epoch_matches_centralized(sim12):
    """Four local filters (channel i -> local i mod 4), fusion-reset every 10-ms epoch,
    gating off: the whole closed loop (aiding, tracking, solution) is the centralized one
    to round-off. With the default chi-square gate the locals judge residuals against
    P / beta and accept a few transients the centralized filter rejects (documented)."""
    import dataclasses as dc
    osc = sim12.scenario.gnss.errors.clock.oscillator
    fc = dc.replace(sim12.scenario.filter, clk_h0=osc.h0, clk_hm2=osc.h_m2, gate=0.0)
    cen = deep.run_deep(sim12, deep.DeepConfig(mode="aided", record=False), seed=5, filter_cfg=fc)
    fed = deep.run_deep(sim12, deep.DeepConfig(mode="aided", record=False, filter="federated",
                                               fusion_period_s=0.01), seed=5, filter_cfg=fc)
    assert fed.stats["fusions"] == fed.stats["epochs"] and fed.stats["local_filters"] == 4
    assert fed.lock_kept
    assert np.abs(fed.errors["pos"] - cen.errors["pos"]).max() < 1e-6
    assert np.abs(fed.errors["vel"] - cen.errors["vel"]).max() < 1e-8
    s_ratio = fed.filter_result.sigma[-1] / cen.filter_result.sigma[-1]
    assert np.all(np.abs(s_ratio - 1.0) < 1e-6)


def test_federated_deep_loop_slow_fusion_keeps_lock_and_consistency(sim12):
    """Fusion once per second: locals aid their own channels in between; the loop stays
    locked and the master's errors stay inside its 3-sigma."""
    r = deep.run_deep(sim12, deep.DeepConfig(mode="aided", filter="federated", fusion_period_s=1.0), seed=7)
    assert r.lock_kept and r.stats["fusions"] == r.stats["epochs"] // 100
    fr = r.filter_result
    j = np.searchsorted(fr.out_idx, 1000 * 2)           # a fusion sample (t = 10 s)
    L = fr.layout
    assert np.all(np.abs(r.errors["pos"][j]) < 3 * fr.sigma[j, L.pos])
    assert np.all(np.abs(r.errors["vel"][j]) < 3 * fr.sigma[j, L.vel])
    with pytest.raises(ValueError, match="fusion_period_s"):
        deep.DeepConfig(filter="federated", fusion_period_s=0.001)
    with pytest.raises(ValueError, match="filter"):
        deep.DeepConfig(filter="bogus")


def test_cli_deep_command(tmp_path, capsys):
    from deepnav.cli.deep import deep_command
    assert deep_command(None, tmp_path / "x", seeds=0) == 2
    assert deep_command("no-such-scenario", tmp_path / "y") == 2
    assert deep_command(None, tmp_path / "z", nav_modes="bogus") == 2
    out = tmp_path / "ok"
    rc = deep_command(None, out, seeds=1, boost_s=5.0, skip="navigation,threshold,federated,gsens")
    assert rc == 0
    res = json.loads((out / "results.json").read_text())
    assert set(res["dynamics"]["lowest_bn_hz"]) == {"unaided", "aided"}
    assert (out / "dynamics.png").exists()
    assert "lowest Bn keeping lock" in capsys.readouterr().out


def test_cli_federated_study(tmp_path, capsys):
    from deepnav.cli.deep import deep_command
    assert deep_command(None, tmp_path / "b", fed_periods="x") == 2
    assert deep_command(None, tmp_path / "c", fed_s=50.0) == 2
    out = tmp_path / "fed"
    rc = deep_command(None, out, seeds=1, skip="dynamics,threshold,navigation,gsens", fed_s=115.0, fed_periods="1")
    assert rc == 0
    res = json.loads((out / "results.json").read_text())["federated"]["variants"]
    assert set(res) == {"centralized", "federated 1 s", "federated 1 s, per channel"}
    assert res["centralized"]["pos_sigma_ratio"] == 1.0
    assert res["federated 1 s"]["pos_sigma_ratio"] >= 1.0           # information lost between fusions
    # one seed, errors from 100 to 115 s: the position error is correlated over tens of
    # seconds, so the window's NEES/dof is about one draw of chi2(3)/3; its 99 % two-sided
    # interval is [0.024, 4.28] (a change of realisation -- e.g. the pull-in schedule --
    # moved the centralized value from 1.05 to 0.22, both inside)
    for v in res.values():
        assert v["losses"] == 0 and 0.024 < v["pos_nees_per_dof"] < 4.28
    assert (out / "federated.png").exists()
    assert "federated" in capsys.readouterr().out


def test_typer_app_registered_as_subcommand(tmp_path):
    import typer
    from typer.testing import CliRunner

    from deepnav.cli import deep as cli_deep
    root = typer.Typer()

    @root.callback()
    def _cb():
        pass
    root.add_typer(cli_deep.app, name="deep")
    r = CliRunner().invoke(root, ["deep", "no-such-scenario", "-o", str(tmp_path / "o")])
    assert r.exit_code == 2 and "error:" in r.output
    r = CliRunner().invoke(root, ["deep", "-o", str(tmp_path / "o"), "--seeds", "0"])
    assert r.exit_code == 2


def test_range_rate_error_record_at_the_table_end(sc):
    """The recorded range-rate error uses the true rate over the epoch's window: a central
    difference inside the signal table, one-sided at its last epoch (it once took half the
    rate there, a 330 m/s 'error'). The last epoch's error stays at the loop's level."""
    sim = deep.simulate_deep(sc, 5, t_end=3.0)
    r = deep.run_deep(sim, deep.DeepConfig(mode="aided"), seed=1)
    assert r.t[-1] == pytest.approx(3.0)
    last, inner = np.nanmax(np.abs(r.prr_err_m_s[-1])), np.nanmax(np.abs(r.prr_err_m_s[-20:-1]))
    assert last < 1.0 and last < 5.0 * inner + 0.1
