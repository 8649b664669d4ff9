"""Irregular IMU sampling: every pass integrates each sample over its own interval.

Truth in closed form: a body fixed on the rotating Earth (ECEF position ``r``, attitude
``C_eb`` constant). In body axes the specific force ``f_b = C_eb^T (-(g(r) + w_ie x
(w_ie x r)))`` and the rate ``w_b = C_eb^T w_ie`` are constant, so the increments of a
sample covering ``dt_k`` are exactly ``w_b dt_k`` and ``f_b dt_k`` (rate-type data held
over any gap, as the CSV reader's 'bridge' policy does). The navigation solution must
stay at ``r`` to the integration error of the step (mm over a minute); stepping with
the nominal ``T`` instead integrates gravity over the wrong time (metres).
"""
from __future__ import annotations

import numpy as np
import pytest

from deepnav.constants import C_LIGHT
from deepnav.earth import dcm_en_ned, geodetic_to_ecef
from deepnav.estimation.engine import FilterConfig, FilterSession, LooseEpochs, NavInit, run_filter
from deepnav.estimation.layout import StateLayout
from deepnav.estimation.smoother import rts_smooth, run_recording_filter
from deepnav.frames import W_IE_E
from deepnav.ins.strapdown import earth_fixed_increments, strapdown_e

LAT, LON, H = np.radians(45.0), np.radians(10.0), 100.0
T_NOM = 1.0 / 150.0          # nominal rate of the log (the header's)


def earth_fixed(dt, yaw=0.3):
    """Exact increments (N,3) of an Earth-fixed IMU over the intervals ``dt`` (N,)."""
    r = np.asarray(geodetic_to_ecef(LAT, LON, H), float)
    c, s = np.cos(yaw), np.sin(yaw)
    C_eb = dcm_en_ned(LAT, LON) @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    return (r, C_eb) + earth_fixed_increments(r, C_eb, dt)


def jitter(n, rng):
    """Hand-held-log-like steps: 6..9 ms (1 ms grid, mostly 6 ms)."""
    return rng.choice([0.006, 0.007, 0.008, 0.009], size=n, p=[0.6, 0.2, 0.1, 0.1])


@pytest.fixture(scope="module")
def logs():
    rng = np.random.default_rng(7)
    dt = jitter(9000, rng)                         # ~ 60 s
    dropped = dt.copy()
    dropped[4000] += dropped[4001]                 # one sample dropped, the next covers both
    dropped = np.delete(dropped, 4001)
    gap = jitter(6000, rng)
    gap[3000] = 5.0                                # a bridged 5 s gap
    return {"jitter": dt, "dropped": dropped, "gap": gap}


@pytest.mark.parametrize("case", ["jitter", "dropped", "gap"])
def test_strapdown_irregular_static(logs, case):
    dt = logs[case]
    r, C_eb, dth, dv = earth_fixed(dt)
    nav = strapdown_e(C_eb, np.zeros(3), r, dth, dv, T_NOM, dt=dt)
    drift = np.linalg.norm(nav.r - r, axis=1).max()
    assert drift < 5e-3, drift                                 # mm over a minute
    assert np.abs(nav.v).max() < 2e-4
    old = strapdown_e(C_eb, np.zeros(3), r, dth, dv, T_NOM)    # nominal T stepping
    assert np.linalg.norm(old.r[-1] - r) > 1.0


def _cfg(layout=("pos", "vel", "att", "clock"), **kw):
    return FilterConfig(layout=StateLayout(layout), frame="e", cov_rate_hz=50.0, gate=0.0, **kw)


@pytest.mark.parametrize("case", ["jitter", "dropped", "gap"])
def test_engine_irregular_static(logs, case):
    dt = logs[case]
    r, C_eb, dth, dv = earth_fixed(dt)
    cfg = _cfg()
    init = NavInit(C_eb, np.zeros(3), r, cdt=100.0, cddt=0.3)
    res = run_filter(None, dth, dv, T_NOM, init, cfg, None, None, dt=dt)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    np.testing.assert_array_equal(res.t, t[res.out_idx])
    drift = np.linalg.norm(res.r - r, axis=1).max()
    assert drift < 5e-3, drift
    # the clock nominal integrates over the actual time: cdt = cdt0 + cddt t
    np.testing.assert_allclose(res.clk[:, 0], 100.0 + 0.3 * res.t, rtol=0, atol=1e-9)
    # the clock covariance is propagated over the elapsed time, however it is partitioned:
    # exact two-state discretization -> the closed form for the total time t (P_final is
    # the covariance at the last propagation, the last output sample)
    tt = res.t[-1]
    s0, s1 = cfg.clk_sigma
    q1, q2 = C_LIGHT ** 2 * cfg.clk_h0 / 2, C_LIGHT ** 2 * 2 * np.pi ** 2 * cfg.clk_hm2
    ic = cfg.layout.start("clock")
    Pc = res.P_final[ic:ic + 2, ic:ic + 2]
    exp = np.array([[s0 ** 2 + s1 ** 2 * tt ** 2 + q1 * tt + q2 * tt ** 3 / 3, s1 ** 2 * tt + q2 * tt ** 2 / 2],
                    [s1 ** 2 * tt + q2 * tt ** 2 / 2, s1 ** 2 + q2 * tt]])
    np.testing.assert_allclose(Pc, exp, rtol=1e-9)
    # the old behaviour (nominal T for every sample) drifts by metres
    old = run_filter(None, dth, dv, T_NOM, init, cfg, None, None)
    assert np.linalg.norm(old.r[-1] - r) > 1.0


def test_session_chunks_irregular(logs):
    """Cutting an irregular run into chunks (re-entrant engine) changes nothing."""
    dt = logs["gap"]
    r, C_eb, dth, dv = earth_fixed(dt)
    cfg = _cfg()
    init = NavInit(C_eb, np.zeros(3), r)
    a = run_filter(None, dth, dv, T_NOM, init, cfg, None, None, dt=dt)
    ses = FilterSession(None, dth, dv, T_NOM, init, cfg, None, dt=dt)
    for k in (1000, 2999, 3000, 3001, 4567, len(dt)):
        ses.advance(k)
    b = ses.result()
    np.testing.assert_array_equal(a.r, b.r)
    np.testing.assert_array_equal(a.sigma, b.sigma)


def test_recording_pass_irregular(logs):
    """Position fixes of the (static) truth at ~1 Hz: with the actual intervals the
    recording pass and the smoother see no vertical accelerometer 'bias'; with the
    nominal T the filter explains the missing gravity integration as one (tens of mg)."""
    from deepnav.imu.grades import ImuSpec
    dt = logs["jitter"]
    r, C_eb, dth, dv = earth_fixed(dt)
    t = np.cumsum(dt)
    idx = np.searchsorted(t, np.arange(1.0, t[-1], 1.0)) + 1
    z = np.concatenate([np.repeat(r[None], idx.size, 0), np.zeros((idx.size, 3))], 1)
    sig = np.concatenate([np.full((idx.size, 3), 0.01), np.full((idx.size, 3), 0.001)], 1)
    meas = LooseEpochs(idx, z, sig)
    cfg = _cfg(("pos", "vel", "att", "accel_bias", "gyro_drift"))
    spec = ImuSpec(accel_bias=0.3, accel_sf=0.0, accel_misalign=0.0, accel_k2=0.0, gyro_drift=1e-4,
                   gyro_sf=0.0, gyro_misalign=0.0, arw=1e-5, vrw=1e-4, rate_hz=1.0 / T_NOM)
    init = NavInit(C_eb, np.zeros(3), r)
    up_b = C_eb.T @ (r / np.linalg.norm(r))            # body components of the local up
    ib = cfg.layout.start("accel_bias")
    out = {}
    for name, d in (("actual", dt), ("nominal", None)):
        rec = run_recording_filter(None, dth, dv, T_NOM, init, cfg, spec, meas, dt=d)
        sm = rts_smooth(rec)
        out[name] = (float(rec.ep_params[-1, 0:3] @ up_b), float(sm.params[0, 0:3] @ up_b),
                     np.abs(rec.ep_r - r).max())
        if d is not None:
            np.testing.assert_allclose(rec.t_meas, t[idx - 1], rtol=0, atol=1e-9)
            np.testing.assert_allclose(sm.t, rec.t_meas)
            assert np.sqrt(rec.Pp[-1, ib + 2, ib + 2]) < 1e-3    # the bias is observed
    b_fwd, b_sm, err = out["actual"]
    assert abs(b_fwd) < 1e-4 and abs(b_sm) < 1e-4, out        # < 10 ug
    assert err < 0.03
    # nominal stepping: v += (f dt_k - b T) + g T per sample, static on average only if
    # the up bias b = g (mean(dt) / T - 1) = 6.8e-2 m/s^2 here (7 mg). The filter finds
    # 5.6e-2: the sample-to-sample part g (T - dt_k) (10 mm/s per sample) is a velocity
    # random walk it does not model, so its estimate is only roughly the mean; hence
    # the loose tolerance on this demonstration of the old behaviour.
    g_fraction = 9.806 * (dt.mean() / T_NOM - 1)
    assert abs(out["nominal"][0] - g_fraction) < 0.3 * abs(g_fraction), (out, g_fraction)
    assert out["nominal"][2] > 0.3                             # and its position is off


def test_bad_intervals_refused():
    r, C_eb, dth, dv = earth_fixed(np.full(10, 0.01))
    init = NavInit(C_eb, np.zeros(3), r)
    for bad in (np.full(9, 0.01), np.r_[np.full(9, 0.01), 0.0], np.r_[np.full(9, 0.01), np.nan]):
        with pytest.raises(ValueError, match="dt"):
            run_filter(None, dth, dv, 0.01, init, _cfg(), None, None, dt=bad)


def test_bridged_gap_covariance_matches_regular_sampling():
    """A bridged 5 s gap is one sample; its covariance is propagated in steps of the
    schedule (same F: static IMU), so P after it matches the same 5 s sampled regularly.
    A single first-order step ``P + Tc (F P + P F^T) + Tc^2 F P F^T + Q Tc`` would miss
    the accelerometer-bias -> position growth (third order in Tc) entirely."""
    from deepnav.estimation.engine import initial_covariance, process_noise
    from deepnav.estimation.error_model import build_F
    from deepnav.imu.grades import ImuSpec
    T = 0.01
    spec = ImuSpec(accel_bias=3e-2, accel_sf=0.0, accel_misalign=0.0, accel_k2=0.0, gyro_drift=1e-4,
                   gyro_sf=0.0, gyro_misalign=0.0, arw=1e-4, vrw=1e-3, rate_hz=100.0)
    cfg = FilterConfig(layout=StateLayout(("pos", "vel", "att", "accel_bias", "gyro_drift", "clock")),
                       frame="e", cov_rate_hz=100.0, gate=0.0, pos_sigma=0.01, vel_sigma=0.01)
    out = []
    for dt in (np.full(500, T), np.array([5.0])):
        r, C_eb, dth, dv = earth_fixed(dt)
        res = run_filter(None, dth, dv, T, NavInit(C_eb, np.zeros(3), r), cfg, spec, None, dt=dt)
        assert res.t[-1] == pytest.approx(5.0, abs=1e-9)
        out.append(np.diag(res.P_final))
    np.testing.assert_allclose(out[1], out[0], rtol=2e-3)
    r, C_eb, dth, dv = earth_fixed(np.ones(1))
    F = build_F(cfg.layout, "e", C_eb, dv[0], dth[0], r, W_IE_E)
    P0 = initial_covariance(cfg, spec)
    q, _ = process_noise(cfg, spec)
    Tc = 5.0
    P1 = P0 + Tc * (F @ P0 + P0 @ F.T) + Tc ** 2 * F @ P0 @ F.T + np.diag(q) * Tc
    ip = cfg.layout.start("pos")
    print("\n5 s gap, position variance: regular", out[0][ip:ip + 3], "bridged", out[1][ip:ip + 3],
          "one first-order step", np.diag(P1)[ip:ip + 3])
    assert np.all(np.diag(P1)[ip:ip + 3] < 0.3 * out[0][ip:ip + 3])
