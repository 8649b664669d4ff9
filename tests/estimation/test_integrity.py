"""Integrity monitor: chi-square false-alarm rate, detection of a growing innovation bias and of
mass rejection, quality flags, covariance re-initialisation, the SPP invariant."""
import math

import numpy as np
import pytest
from scipy.stats import binom

from deepnav.estimation.integrity import (
    DivergenceMonitor,
    IntegrityConfig,
    Quality,
    monitor_epochs,
    quality_flags,
    reinit_covariance,
    rms3d,
    spp_invariant,
)


def test_nis_false_alarm_rate_is_p_nis():
    """Consistent filter, one epoch per window (1 Hz, window 1 s), 8 scalars an epoch: the
    fraction of epochs the NIS test fires is p_nis (binomial 99.9 % band)."""
    rng = np.random.default_rng(5)
    K, m, p = 40000, 8, 0.01
    nis = rng.chisquare(m, K)
    t = np.arange(K, dtype=float)
    ev = monitor_epochs(t, nis, np.full(K, m), np.zeros(K, int),
                        IntegrityConfig(window_s=1.0, p_nis=p, min_scalars=1, persist_s=0.0))
    lo, hi = binom.ppf([0.0005, 0.9995], K, p)
    assert lo <= len(ev) <= hi, (len(ev), lo, hi)
    assert all(e.reason == "nis" for e in ev)


def test_detects_growing_bias_and_mass_rejection():
    rng = np.random.default_rng(6)
    K, m = 600, 8
    t = np.arange(K, dtype=float)
    # residuals nu/sqrt(S) ~ N(mu_k, 1): a bias growing from epoch 300 at 0.05 sigma/epoch
    mu = np.where(t >= 300, 0.05 * (t - 300), 0.0)
    z = rng.standard_normal((K, m)) + mu[:, None]
    acc = np.abs(z) < 5.0                        # the filter's 5-sigma gate
    nis = np.sum(np.where(acc, z * z, 0.0), axis=1)
    ev = monitor_epochs(t, nis, acc.sum(1), (~acc).sum(1), IntegrityConfig())
    assert ev and all(e.t >= 300 for e in ev)
    first = ev[0]
    assert first.t < 300 + 40            # fires before the bias reaches 2 sigma
    assert first.t - first.stats["firing_since"] >= 5.0          # persistence (persist_s)
    assert first.reason == "nis"
    later = [e for e in ev if e.reason == "reject_rate"]
    assert later and later[0].t > first.t         # at 5+ sigma most scalars are gated out


def test_restart_cooldown_and_bad_input():
    mon = DivergenceMonitor(IntegrityConfig(window_s=5.0, cooldown_s=10.0, min_scalars=4, persist_s=0.0))
    assert mon.update(0.0, 1000.0, 4, 0) is not None
    mon.restarted(0.5)
    assert mon.update(5.0, 1000.0, 4, 0) is None          # quiet
    assert mon.update(11.0, 1000.0, 4, 0) is not None
    assert [e.kind for e in mon.events] == ["divergence", "reinit", "divergence"]
    with pytest.raises(ValueError, match="bad epoch"):
        mon.update(12.0, math.nan, 4, 0)


def test_quality_flags():
    out_idx = np.array([0, 10, 20, 30, 40])
    f = quality_flags(out_idx, meas_idx=[5, 15, 25], n_accepted=[3, 0, 2], constrained_idx=[33],
                      reinit_idx=[25])
    assert f.tolist() == [Quality.COASTING, Quality.GNSS, Quality.COASTING,
                          Quality.GNSS | Quality.REINIT, Quality.COASTING | Quality.CONSTRAINED]
    # with an age of 12 samples: the update at 5 still counts at row 10 and 15 at row 20 is
    # rejected-only, 25 covers rows 30; the constraint at 33 covers row 40
    f = quality_flags(np.arange(0, 50, 5), meas_idx=[5, 15, 25], n_accepted=[3, 0, 2], constrained_idx=[33],
                      max_age=12)
    assert [bool(x & Quality.GNSS) for x in f] == [False, True, True, True, False, True, True, True, False,
                                                   False]
    assert [bool(x & Quality.CONSTRAINED) for x in f] == [False] * 7 + [True, True, True]


def test_reinit_covariance_keeps_instruments():
    rng = np.random.default_rng(1)
    A = rng.standard_normal((17, 17))
    P = A @ A.T + 17 * np.eye(17)
    pos, vel, att, inst = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 17)
    Pn = reinit_covariance(P, [(pos, 10.0), (vel, [1.0, 1.0, 2.0])])
    assert np.allclose(Pn[inst, inst], P[inst, inst])
    assert np.allclose(Pn[att, att], P[att, att]) and np.allclose(Pn[att, inst], P[att, inst])
    assert np.allclose(Pn[pos, pos], 100 * np.eye(3))
    assert np.allclose(np.diag(Pn[vel, vel]), [1, 1, 4])
    assert np.all(Pn[0:6, 6:] == 0) and np.all(Pn[6:, 0:6] == 0)
    assert np.all(np.linalg.eigvalsh(Pn) > 0)


def test_spp_invariant():
    rng = np.random.default_rng(2)
    ref = rng.standard_normal((500, 3)) * 100
    spp = ref + 3.0 * rng.standard_normal((500, 3))
    good = ref + 0.5 * rng.standard_normal((500, 3))
    bad = ref + 5.0 * rng.standard_normal((500, 3))
    assert spp_invariant(good, spp, ref)["ok"] and not spp_invariant(bad, spp, ref)["ok"]
    assert abs(spp_invariant(good, spp, ref)["spp_rms_m"] - 3 * math.sqrt(3)) < 0.3
    cov = np.repeat((9.0 * np.eye(3))[None], 500, axis=0)
    s_good, s_bad = spp_invariant(good, spp, cov_spp=cov), spp_invariant(bad, spp, cov_spp=cov)
    assert s_good["ok"] and not s_bad["ok"]
    assert abs(s_good["spp_scatter_m"] - 3 * math.sqrt(3)) < 1e-12
    assert math.isnan(rms3d(np.full((2, 3), np.nan)))
    with pytest.raises(ValueError, match="covariances"):
        spp_invariant(good, spp)


def test_persistence_ignores_momentary_excess():
    """A 2-s NIS excess (a single bad window) is not a divergence with persist_s = 5 s; a
    lasting one is, once, after 5 s."""
    K, m = 100, 8
    t = np.arange(K, dtype=float)
    nis = np.full(K, float(m))
    nis[20:22] = 200.0
    nis[50:] = 200.0
    ev = monitor_epochs(t, nis, np.full(K, m), np.zeros(K, int),
                        IntegrityConfig(window_s=1.0, min_scalars=1, persist_s=5.0))
    assert [e.t for e in ev][:1] == [55.0]
    assert all(e.t >= 55.0 for e in ev) and len(ev) == len(range(55, K, 6))


def test_psins_vehicle_never_worse_than_spp():
    """Real PSINS vehicle file (no reference): the filter's antenna position against SPP of
    the same GNSS data stays inside sqrt(2) x SPP's own predicted 3-D scatter (module doc),
    and the windowed monitor declares no divergence on the real innovations."""
    import dataclasses
    from pathlib import Path

    from deepnav.process import load_process_config, process
    from deepnav.process.stats import spp_comparison_table

    from ..conftest import data_path
    data_path("psins-vehicle", "insgpseo_tc.mat")
    cfg = load_process_config(Path(__file__).resolve().parents[2] / "examples" / "process_psins_vehicle.toml")
    res = process(dataclasses.replace(cfg, filter=dataclasses.replace(cfg.filter, smoother=False)))
    tab = spp_comparison_table(res).to_pydict()
    d = np.column_stack([tab["d_e_m"], tab["d_n_m"], tab["d_u_m"]])      # SPP minus filter, ENU
    sh, su = np.asarray(tab["sig_h_m"]), np.asarray(tab["sig_u_m"])
    cov = np.zeros((len(sh), 3, 3))
    cov[:, 0, 0] = cov[:, 1, 1] = sh ** 2
    cov[:, 2, 2] = su ** 2
    inv = spp_invariant(np.zeros_like(d), d, cov_spp=cov)
    assert inv["ok"], inv
    assert inv["filter_minus_spp_rms_m"] < 0.6 * inv["bound"]
    fw = res.forward
    n_rows = np.sum(np.isfinite(fw.innov_var) & (fw.innov_var > 0), axis=(1, 2))
    ev = monitor_epochs(fw.meas_idx * res.T, fw.nis, fw.nmeas, np.maximum(n_rows - fw.nmeas, 0))
    assert not ev


@pytest.mark.slow
def test_recovery_after_unmodelled_fault():
    """Walk preset (all satellites), GNSS out 40-60 s while an unmodelled 2 m/s^2
    accelerometer step corrupts the INS: the plain filter comes back 360 m off and gates out
    every measurement for the rest of the run (diverged); under the monitor the run is
    declared divergent 5 s after the outage (rejection rate), re-started at the next SPP fix
    with the instrument estimates kept, and ends far below SPP's error."""
    import dataclasses

    from deepnav import pipeline as P
    from deepnav.estimation.engine import run_filter
    from deepnav.estimation.integrity import run_with_recovery
    from deepnav.scenarios.config import EventWindow, load_scenario

    sc = load_scenario("walk")
    sc = dataclasses.replace(sc, few_satellites=(), outages=(EventWindow(40.0, 20.0),))
    seed = np.random.SeedSequence(sc.seed).spawn(1)[0]
    sim = P.simulate(sc, seed)
    dv = sim.imu.dv_b.copy()
    t = sim.truth.t[1:]
    dv[(t >= 40) & (t < 60), 0] += 2.0 * sim.truth.dt
    sim = dataclasses.replace(sim, imu=dataclasses.replace(sim.imu, dv_b=dv))
    ep = P.receiver_epochs(sim)
    init = P.initial_state(sim, P.seed_streams(seed)["init"], ep)
    r_e, _, _ = sim.truth.ecef()
    dt = sim.truth.dt
    plain = run_filter(None, sim.imu.dtheta_b, dv, dt, init, sc.filter, sc.imu, ep)
    e_plain = np.linalg.norm(plain.r - r_e[plain.out_idx], axis=1)
    late = plain.meas_idx * dt > 61.0
    assert not plain.accepted[late].any()                     # everything gated out: diverged
    assert e_plain[-1] > 1000.0
    spp = P.receiver_spp(sim)
    k = np.asarray(spp.meta["k"])
    rr = run_with_recovery(None, sim.imu.dtheta_b, dv, dt, init, sc.filter, sc.imu, ep, (k, spp.r_e, spp.v_e))
    kinds = [(e.kind, e.reason) for e in rr.events]
    assert kinds[:2] == [("divergence", "reject_rate"), ("reinit", "divergence")], kinds
    assert 64.9 <= rr.events[0].t <= 66.0 and len(rr.reinit_idx) == 1
    st = rr.stitched()
    e = np.linalg.norm(st["r"] - r_e[st["idx"]], axis=1)
    tt = st["idx"] * dt
    spp_rms = float(np.sqrt(np.nanmean(np.sum((spp.r_e - r_e[k]) ** 2, axis=1))))
    assert np.sqrt(np.mean(e[tt > 75.0] ** 2)) < 0.25 * spp_rms
    assert np.array_equal(np.flatnonzero(st["quality"] & Quality.REINIT), [np.searchsorted(st["idx"], rr.reinit_idx[0])])
    # the instrument estimates survive the re-start
    (k0a, ra), (k0b, rb) = rr.segments
    j = np.searchsorted(k0a + ra.out_idx, k0b)
    assert k0a + ra.out_idx[j] == k0b
    assert np.allclose(rb.params[0], ra.params[j], rtol=0, atol=1e-12)
