"""Still / static detector: chi-square false-alarm rate, simulated MEMS still/moving/hand-held
segments, and the real PSINS files (vehicle static for ~69.5 s; laser gyro fully static)."""
import math

import numpy as np
import pytest
from scipy.stats import binom

from deepnav.constants import DEG, DEG_PER_H, OMEGA_E
from deepnav.earth import normal_gravity
from deepnav.ins.static_detect import (
    StaticDetectorConfig,
    detect_static,
    noise_floor,
    span_means,
    spans_of,
    window_statistic,
)
from deepnav.io.errors import InputError

from ..conftest import data_path

RATE = 100.0
G = 9.80
# MEMS-grade white noise: VRW 0.1 m/s/sqrt(h) * 6 ... per-sample sigmas at 100 Hz
SA = 0.02        # m/s^2 per sample (2 mg)
SG = 0.002       # rad/s per sample (0.11 deg/s)


def _sim(seg_list, seed=0, bias_g=(2e-3, -1e-3, 5e-4), bias_a=(0.05, -0.03, 0.02)):
    """Increments of a MEMS IMU through segments [(kind, seconds)], FRD body, level.
    kinds: still, walk (2 Hz steps: vertical +-2 m/s^2, forward +-1 m/s^2, pitch/roll
    rocking 0.3 rad/s), hand (tremor 8-12 Hz, 0.03 m/s^2 and 0.006 rad/s rms per axis plus a
    slow 0.5 Hz sway of 0.01 rad/s and a net 5 deg tilt), spin (a smooth steady yaw rotation of 0.1 rad/s, beyond the hand-held rate allowance)."""
    rng = np.random.default_rng(seed)
    f, w, lab = [], [], []
    for kind, T in seg_list:
        n = int(round(T * RATE))
        t = np.arange(n) / RATE
        fs = np.tile([0.0, 0.0, -G], (n, 1))
        ws = np.zeros((n, 3))
        if kind == "walk":
            ph = rng.uniform(0, 2 * np.pi)
            fs[:, 2] += 2.0 * np.sin(2 * np.pi * 2.0 * t + ph)
            fs[:, 0] += 1.0 * np.sin(2 * np.pi * 2.0 * t + ph + 1.0)
            ws[:, 0] += 0.3 * np.sin(2 * np.pi * 1.0 * t)
            ws[:, 1] += 0.3 * np.sin(2 * np.pi * 2.0 * t + ph)
        elif kind == "hand":
            for j in range(3):
                fr = rng.uniform(8, 12)
                fs[:, j] += 0.03 * math.sqrt(2) * np.sin(2 * np.pi * fr * t + rng.uniform(0, 6.3))
                ws[:, j] += 0.006 * math.sqrt(2) * np.sin(2 * np.pi * fr * t + rng.uniform(0, 6.3))
                ws[:, j] += 0.01 * np.sin(2 * np.pi * 0.5 * t + rng.uniform(0, 6.3))
            ws[:, 0] += 5 * DEG * (1 - np.cos(2 * np.pi * t / T)) / T   # put back 5 deg tilted
        elif kind == "spin":
            ws[:, 2] += 0.1
        elif kind != "still":
            raise ValueError(kind)
        f.append(fs)
        w.append(ws)
        lab += [kind] * n
    f = np.concatenate(f) + np.asarray(bias_a) + SA * rng.standard_normal((len(lab), 3))
    w = np.concatenate(w) + np.asarray(bias_g) + SG * rng.standard_normal((len(lab), 3))
    dt = np.full(len(lab), 1.0 / RATE)
    return w * dt[:, None], f * dt[:, None], dt, np.array(lab)


def _cfg(**kw):
    base = dict(accel_sigma=SA, gyro_sigma=SG, g=G, g_tol=0.3, rate_tol=0.02, p_fa=1e-3,
                sway_accel=0.05, sway_gyro=0.01, sway_rate_tol=0.03)
    base.update(kw)
    return StaticDetectorConfig(**base)


def test_false_alarm_rate_matches_chi_square():
    """Independent still windows: the fraction above the chi-square(6(W-1)) quantile is p_fa."""
    dth, dv, dt, _ = _sim([("still", 2000.0)], seed=1)
    W, p = 100, 0.05
    T, _, _ = window_statistic(dv / dt[:, None], dth / dt[:, None], W, np.full(3, SA), np.full(3, SG))
    centres = np.arange(W // 2, len(dt) - W // 2, W)          # non-overlapping windows
    from scipy.stats import chi2
    k = int(np.sum(T[centres] > chi2.isf(p, 6 * (W - 1))))
    n = len(centres)
    lo, hi = binom.ppf([0.0005, 0.9995], n, p)
    assert lo <= k <= hi, (k, n, lo, hi)
    assert abs(np.mean(T[centres]) / (6 * (W - 1)) - 1.0) < 0.01


def test_segments_still_walk_hand_spin():
    segs = [("still", 20.0), ("walk", 20.0), ("still", 10.0), ("hand", 20.0), ("spin", 10.0),
            ("still", 10.0)]
    dth, dv, dt, lab = _sim(segs, seed=2)
    r = detect_static(dth, dv, dt, _cfg())
    edge = np.zeros(len(lab), bool)                 # samples within a window of a change
    ch = np.nonzero(lab[1:] != lab[:-1])[0] + 1
    for c in ch:
        edge[max(0, c - r.window):c + r.window] = True
    inner = ~edge
    for kind, want_static, want_still in [("still", (0.99, 1.0), (0.99, 1.0)),
                                          ("walk", (0.0, 0.0), (0.0, 0.0)),
                                          ("hand", (0.0, 0.05), (0.95, 1.0)),
                                          ("spin", (0.0, 0.0), (0.0, 0.0))]:
        m = (lab == kind) & inner
        fs, fl = r.static[m].mean(), r.still[m].mean()
        assert want_static[0] <= fs <= want_static[1], (kind, "static", fs)
        assert want_still[0] <= fl <= want_still[1], (kind, "still", fl)
    # three still segments -> three static spans (plus nothing else of >= 1 s)
    assert len(r.static_spans) == 3


def test_gyro_bias_only_from_static_spans():
    """A still record interrupted by a hand-held episode (slow sway): the static spans give the
    gyro bias within its noise; the plain mean over everything does not."""
    bias = np.array([2e-3, -1e-3, 5e-4])
    dth, dv, dt, lab = _sim([("still", 30.0), ("hand", 10.0), ("still", 30.0)], seed=3, bias_g=bias)
    r = detect_static(dth, dv, dt, _cfg())
    wm, _, T = span_means(dth, dv, dt, r.static_spans)
    tol = 4 * SG / math.sqrt(T * RATE)
    assert np.all(np.abs(wm - bias) < tol), (wm - bias, tol)
    assert T > 55.0
    w_all, _, T_all = span_means(dth, dv, dt, [[0, len(dt)]])
    assert np.max(np.abs(w_all - bias)) > 3 * SG / math.sqrt(T_all * RATE)


def test_spans_of_and_bad_input():
    assert spans_of([0, 1, 1, 0, 1, 1, 1, 0], 2).tolist() == [[1, 3], [4, 7]]
    assert spans_of([1, 1, 0, 1], 2).tolist() == [[0, 2]]
    assert spans_of([0, 0], 1).shape == (0, 2)
    dth, dv, dt, _ = _sim([("still", 2.0)])
    with pytest.raises(InputError, match="window_s"):
        detect_static(dth, dv, dt, _cfg(window_s=10.0))
    with pytest.raises(InputError, match="accel_sigma"):
        detect_static(dth, dv, dt, _cfg(accel_sigma=-1.0))
    bad = dv.copy()
    bad[5, 1] = np.nan
    with pytest.raises(InputError, match="non-finite"):
        detect_static(dth, bad, dt, _cfg())


def test_from_densities():
    c = StaticDetectorConfig.from_densities(1e-3, 2e-4, 400.0)
    assert np.allclose(c.accel_sigma, 0.02) and np.allclose(c.gyro_sigma, 0.004)


def test_psins_vehicle_static_part():
    """Real MEMS vehicle file: still from the start to ~69.5 s (data README), moving after.
    The 'static' spans avoid the two disturbances (someone moving in the car near 17-19 s
    and 56-69 s: gyro std up to 30x the floor); their mean rate agrees with the Earth rate
    (vertical component W sin L, horizontal W cos L, heading-free) within a few deg/h,
    the plain mean over 0-69 s does not."""
    from deepnav.io.psins import read_psins_tc_mat
    log = read_psins_tc_mat(data_path("psins-vehicle", "insgpseo_tc.mat")).imu
    t = log.t - log.t[0] + log.intervals[0]
    lat = 34.03 * DEG
    sa, sg = noise_floor(log.dtheta_b, log.dv_b, log.intervals)       # vibration floor of the parked car
    cfg = StaticDetectorConfig(accel_sigma=sa, gyro_sigma=sg, g=float(normal_gravity(lat, 405.0)),
                               g_tol=0.3, rate_tol=0.01, sway_rate_tol=0.005)
    r = detect_static(log.dtheta_b, log.dv_b, log.intervals, cfg)
    first = r.still_spans[0]
    assert first[0] == 0
    assert 69.0 <= t[first[1] - 1] <= 70.3, t[first[1] - 1]
    assert not r.still[t > 71.5].any()
    assert not r.static[(t > 17.2) & (t < 18.8)].any()
    assert not r.static[(t > 57.0) & (t < 59.0)].any()
    up_e, hor_e = OMEGA_E * math.sin(lat), OMEGA_E * math.cos(lat)

    def earth_split(spans):
        wm, fm, T = span_means(log.dtheta_b, log.dv_b, log.intervals, spans)
        up = fm / np.linalg.norm(fm)                       # FRD: f at rest points up
        return wm @ up, np.linalg.norm(wm - (wm @ up) * up), T

    u, h, T = earth_split(r.static_spans)
    assert T > 10.0
    assert abs(u - up_e) < 3 * DEG_PER_H and abs(h - hor_e) < 3 * DEG_PER_H, (u / DEG_PER_H, h / DEG_PER_H)
    u_all, h_all, _ = earth_split([[0, int(np.searchsorted(t, 69.0))]])
    assert abs(h_all - hor_e) > 3 * DEG_PER_H            # disturbances bias the plain mean


def test_laser_gyro_fully_static():
    """Navigation-grade laser gyro, 31 min static: almost all still; the static-span mean
    rate reproduces the Earth rate at 34.246 N to 0.05 deg/h (vertical and horizontal)."""
    from deepnav.io.psins import read_psins_imu
    log, hdr = read_psins_imu(data_path("psins-lasergyro-static", "lasergyro.imu"))
    sa, sg = noise_floor(log.dtheta_b, log.dv_b, log.intervals, quantile=0.5)
    cfg = StaticDetectorConfig(accel_sigma=sa, gyro_sigma=sg, g=hdr.g, g_tol=0.05, rate_tol=1e-3,
                               sway_accel=0.05, sway_gyro=1e-3)
    r = detect_static(log.dtheta_b, log.dv_b, log.intervals, cfg)
    assert r.still.mean() > 0.95 and r.static.mean() > 0.6
    wm, fm, T = span_means(log.dtheta_b, log.dv_b, log.intervals, r.static_spans)
    up = fm / np.linalg.norm(fm)
    assert abs(wm @ up - OMEGA_E * math.sin(hdr.lat)) < 0.05 * DEG_PER_H
    assert abs(np.linalg.norm(wm - (wm @ up) * up) - OMEGA_E * math.cos(hdr.lat)) < 0.05 * DEG_PER_H
