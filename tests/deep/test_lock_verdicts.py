"""Loss of lock from truth vs from the detectors; ultra-tight mode; table resampling."""
from __future__ import annotations

import numpy as np
import pytest

from deepnav import deep
from deepnav.scenarios.config import load_scenario
from deepnav.tracking.detectors import power_detector_threshold_dbhz


@pytest.fixture(scope="module")
def sim10():
    return deep.simulate_deep(load_scenario("paper"), 1, t_end=10.0)


def test_mode_parameters():
    u = deep.DeepConfig(mode="ultra")
    assert u.T_s == 0.02 and u.rate_hz == 50.0 and u.pullin_hz == pytest.approx(5.0)
    assert deep.loop_config(u).pll_disc == "costas" and u.pullin_cyc == 0.25
    k = deep.DeepConfig(mode="ultra", wipeoff="known", p_fa=1e-3)
    assert deep.loop_config(k).pll_disc == "pilot_linear" and k.pullin_cyc == 0.5
    assert deep.loop_config(deep.DeepConfig(mode="ultra", wipeoff="known", known_disc="atan2")).pll_disc == "pilot"
    assert u.dll_hz == 0.05 and deep.DeepConfig(mode="aided").dll_hz == 0.5
    assert deep.loop_config(k).pld_kind == "pilot_norm" and deep.loop_config(u).pld_kind == "costas_norm"
    assert deep.loop_config(k).pld_tau_s == 2.0 and deep.loop_config(u).pld_tau_s == 1.0
    assert deep.loop_config(deep.DeepConfig()).pld_kind == "ratio"
    assert deep.DeepConfig(mode="aided").pullin_hz == pytest.approx(5.0)
    assert deep.loop_config(k).cn0_estimator == "power"
    assert k.detector_window == 4.0 and deep.DeepConfig(mode="aided", p_fa=1e-3).detector_window == 1.0
    assert deep.DeepConfig(mode="vector", p_fa=1e-3).detector_window == 8.0 and u.detector_window == 1.0
    assert k.detector_threshold_dbhz == pytest.approx(power_detector_threshold_dbhz(0.02, 4.0, 4e-3))
    assert deep.loop_config(k).cn0_window_s == 4.0
    assert deep.DeepConfig(mode="aided").rate_hz == 100.0 and deep.DeepConfig().detector_threshold_dbhz == 20.0
    assert not deep.loop_config(deep.DeepConfig(verdict="truth")).reacquire
    with pytest.raises(ValueError):
        deep.DeepConfig(verdict="bogus")
    with pytest.raises(ValueError):
        deep.DeepConfig(mode="ultra", wipeoff="maybe")
    assert deep.variant_kw("ultra-known") == {"mode": "ultra", "wipeoff": "known"}
    nc = deep.variant_config("ultra-nc")
    assert deep.variant_kw("ultra-nc") == {"mode": "vector", "T": 0.02, "aid_rate_hz": 50.0}
    assert nc.T_s == 0.02 and nc.rate_hz == 50.0 and deep.loop_config(nc).carrier_loop == "open"
    assert "ultra-nc" in deep.THRESHOLD_VARIANTS


def test_resample_table_is_every_other_epoch(sim10):
    tb = sim10.table
    t50 = deep.resample_table(tb, 50.0)
    assert t50.rate_hz == 50.0 and t50.n_epochs == (tb.n_epochs + 1) // 2
    np.testing.assert_array_equal(t50.pr_phase, tb.pr_phase[::2])
    np.testing.assert_array_equal(t50.visible, tb.visible[::2])
    assert deep.resample_table(tb, 100.0) is tb
    with pytest.raises(ValueError):
        deep.resample_table(tb, 30.0)


@pytest.mark.parametrize("wipeoff", ["known", "estimated"])
def test_ultra_tracks_at_nominal(sim10, wipeoff):
    r = deep.run_deep(sim10, deep.DeepConfig(mode="ultra", wipeoff=wipeoff, verdict="truth", p_fa=1e-3), seed=3)
    assert r.lock_kept and r.n_slips == 0 and r.n_reacq == 0
    assert r.t[1] - r.t[0] == pytest.approx(0.02)                # 50-Hz epochs
    d = r.dphi_cyc[r.t > 6.0].astype(float)                      # after the reference is taken
    assert np.isfinite(d).any()
    assert np.sqrt(np.nanmean(d ** 2)) * 360 < 10.0              # 3-4 deg (oscillator + aiding), not a slip
    assert np.abs(r.errors["vel"][-1]).max() < 0.05


def test_truth_and_detector_verdicts_separate(sim10):
    """Far below threshold the true phase errors leave the discriminator range (truth) and the
    designed power detector (13.9-15.3 dB-Hz) sees no signal at ~8 dB-Hz (detector); each
    verdict counts only its own events."""
    kw = dict(mode="aided", cn0_offset_db=-30.0, p_fa=1e-3)
    rt = deep.run_deep(sim10, deep.DeepConfig(verdict="truth", stop_on_loss=True, **kw), seed=1)
    assert not rt.lock_kept and rt.n_slips >= 1
    rd = deep.run_deep(sim10, deep.DeepConfig(verdict="detector", stop_on_loss=True, **kw), seed=1)
    assert not rd.lock_kept and rd.n_reacq >= 1
    # at nominal C/N0 neither verdict reports a loss
    for v in ("truth", "detector"):
        assert deep.run_deep(sim10, deep.DeepConfig(mode="aided", verdict=v, p_fa=1e-3, record=False), seed=1).lock_kept


def test_threshold_table_renders_both_verdicts(tmp_path):
    """The CLI table and figure of the threshold study (a hand-made result dict)."""
    from rich.console import Console

    from deepnav.cli.deep import _threshold_table
    from deepnav.plots.deep import threshold_figure
    vs = ("unaided", "ultra-known")
    th = {"t_end_s": 150.0, "n_seeds": 3, "p_fa_per_second": 1e-3, "detector_window_s": {"unaided": 1.0, "ultra-known": 4.0}, "T_s": {"unaided": 1e-3, "ultra-known": 0.02},
          "pll_bn_hz": {"unaided": 18.0, "ultra-known": 3.0},
          "detector_threshold_dbhz": {"unaided": 19.9, "ultra-known": 13.9},
          "verdicts": {v: {"threshold_cn0_dbhz": {"unaided": 31.3, "ultra-known": 18.2 if v == "truth" else float("nan")},
                           "at_search_bound": {m: False for m in vs},
                           "gain_over_unaided_db": {"unaided": 0.0, "ultra-known": 13.1}} for v in ("truth", "detector")}}
    con = Console(record=True, width=200)
    con.print(_threshold_table(th))
    txt = con.export_text()
    assert "truth: threshold" in txt and "detector: threshold" in txt and "18.2" in txt and "13.9" in txt
    assert threshold_figure(th, tmp_path / "t.png").stat().st_size > 1000
