"""Write a synthetic hand-held MEMS IMU log consistent with the REAL u-blox walk log.

    python examples/make_synthetic_walk_imu.py [UBX] [OUT.csv] [--seed N]

(defaults: ../shared/data/ubx-2025-08-28/gnss_1730.ubx and examples/out/walk_imu.csv, the
path ``examples/process_ubx_walk.toml`` reads). The u-blox log has no IMU; this makes one
so that ``deepnav process`` can run its real GNSS measurements tightly coupled.

Truth motion (ECEF, body axes forward-right-down):

* position: the receiver's NAV-PVT (4 Hz, RTK float/fixed) in local east-north-up about
  the first fix, fitted with quintic smoothing splines (``s = n (2 cm)^2`` per axis), plus a
  hand-held step bounce ``u(t) = A w(t) cos(2 pi f_step t)`` (A = 2 cm, f_step = 2 Hz:
  a vertical acceleration of +-3.2 m/s^2 at the step rate) while walking;
* heading: the direction of the smoothed horizontal velocity while faster than 0.4 m/s,
  held when slower, smoothed with a 0.5 s Gaussian; roll/pitch wobble
  ``2 deg w sin(2 pi f_step/2 t)`` / ``1.5 deg w sin(2 pi f_step t + 0.3)`` (sway at the
  stride rate, nod at the step rate); ``w(t)`` in [0, 1] ramps with the speed (0 at rest);
* that table at 100 Hz is interpolated by :func:`deepnav.trajectory.from_file` 's quintic
  spline model, and the IMU increments (angular rate and specific force integrated by
  Gauss-Legendre quadrature) are taken over an irregular grid: steps of 6 ms (80 %) or
  7, 8, 9 ms (~160 Hz), like a real logger.

Sensor errors (MEMS, seeded): accelerometer biases (+2.0, -3.0, +1.5) mg, gyro biases
(+15, -10, +8) deg/h, white noise ARW 0.228 deg/sqrt(h), VRW 0.041 m/s/sqrt(h) (the
ICM-45686 figures of the drive-0708 author). Output CSV, one header line::

    t,gx,gy,gz,ax,ay,az          t GPS seconds of week (end of the sample's interval),
                                 gyro deg/s, accel g (mean rate over the interval)

i.e. ``[imu.layout] kind = "rate"``, ``gyro_unit = "deg/s"``, ``accel_unit = "g"``,
``time_scale = "gps_sow"``. Also returns the truth (sample times, ECEF antenna position)
for tests (:func:`make_walk_imu`).
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

ACCEL_BIAS_MG = (2.0, -3.0, 1.5)
GYRO_BIAS_DEG_H = (15.0, -10.0, 8.0)
ARW_DEG_SQRTH = 0.228
VRW_M_S_SQRTH = 0.041


def walk_truth(pvt, rate_hz: float = 100.0, f_step: float = 2.0, bounce_m: float = 0.02, yaw_offset=0.0,
               extra_att=None):
    """The truth spline model (``trajectory.from_file._SplineModel``) on the NAV-PVT span:
    returns (model, t0 GPS s of week, t1). ``yaw_offset`` (rad): a constant, or a callable
    of the time since the start (s) -> (n,) rad (the device turned about its vertical
    from the walking direction, e.g. held sideways for part of the walk); ``extra_att``:
    a callable ``(tg - t0, w) -> (n, 3)`` rad added to roll, pitch, yaw (hand tremor and
    wander; ``w`` in [0, 1] is the walking weight, 0 at rest)."""
    from scipy.interpolate import UnivariateSpline
    from scipy.ndimage import gaussian_filter1d

    from deepnav.constants import DEG
    from deepnav.earth import dcm_en_enu, ecef_to_geodetic
    from deepnav.trajectory.from_file import _SplineModel
    t = np.asarray(pvt["sow"], float)
    r = np.asarray(pvt["r_e"], float)
    lat0, lon0, _ = ecef_to_geodetic(r[0])
    C = dcm_en_enu(lat0, lon0)                      # ENU -> ECEF
    enu = (r - r[0]) @ C
    sp = [UnivariateSpline(t, enu[:, j], k=5, s=t.size * 0.02 ** 2) for j in range(3)]
    tg = np.arange(t[0], t[-1] + 1e-9, 1.0 / rate_hz)
    p = np.stack([s(tg) for s in sp], 1)
    v = np.stack([s(tg, 1) for s in sp], 1)
    speed = np.hypot(v[:, 0], v[:, 1])
    w = np.clip((speed - 0.2) / 0.6, 0.0, 1.0)
    w = gaussian_filter1d(w, 0.3 * rate_hz)
    yaw = np.arctan2(v[:, 0], v[:, 1])              # heading from north, east positive
    fast = speed > 0.4
    i_f = np.flatnonzero(fast)
    if i_f.size:
        hold = np.maximum.accumulate(np.where(fast, np.arange(tg.size), 0))
        hold[: i_f[0]] = i_f[0]
        yaw = np.unwrap(yaw[hold])
    else:
        yaw = np.zeros(tg.size)
    yaw = gaussian_filter1d(yaw, 0.5 * rate_hz)
    yaw = yaw + (yaw_offset(tg - t[0]) if callable(yaw_offset) else yaw_offset)
    ph = 2 * np.pi * f_step * (tg - t[0])
    roll = 2.0 * DEG * w * np.sin(ph / 2)
    pitch = 1.5 * DEG * w * np.sin(ph + 0.3)
    if extra_att is not None:
        da = extra_att(tg - t[0], w)
        roll, pitch, yaw = roll + da[:, 0], pitch + da[:, 1], yaw + da[:, 2]
    p[:, 2] += bounce_m * w * np.cos(ph)
    r_g = r[0] + p @ C.T
    return _SplineModel(tg, r_g, roll, pitch, yaw, 0.0, 0.0), float(tg[0]), float(tg[-1])


def make_walk_imu(ubx, out_csv, seed: int = 1, pvt=None, accel_bias_mg=ACCEL_BIAS_MG,
                  gyro_bias_deg_h=GYRO_BIAS_DEG_H, stamp_offset_s: float = 0.0, yaw_offset_deg: float = 0.0,
                  gyro_sf=(0.0, 0.0, 0.0), accel_sf=(0.0, 0.0, 0.0)):
    """Write the CSV (module doc). Returns the truth at the sample end times: dict(t (N,)
    GPS s of week, r_e (N,3) ECEF m, C_eb (N,3,3) body FRD -> ECEF, n, rate_hz).
    Variations for robustness checks: the biases; ``stamp_offset_s`` added to the written
    stamps (a logger whose clock is off); ``yaw_offset_deg`` the device turned about its
    vertical from the walking direction (held sideways); ``gyro_sf`` / ``accel_sf`` per-axis
    scale-factor errors (output = (1 + s) x true)."""
    from deepnav.constants import DEG, DEG_PER_H, G0, MG
    from deepnav.trajectory._quadrature import integrate_intervals
    if pvt is None:
        from deepnav.gnss.ubx import read_ubx
        pvt = read_ubx(ubx).pvt
    model, t0, t1 = walk_truth(pvt, yaw_offset=yaw_offset_deg * np.pi / 180.0)
    rng = np.random.default_rng(seed)
    n_est = int((t1 - t0) / 0.006) + 10
    steps = np.where(rng.random(n_est) < 0.8, 0.006, rng.choice([0.007, 0.008, 0.009], n_est))
    tg = t0 + np.concatenate([[0.0], np.cumsum(steps)])
    tg = tg[tg <= t1]
    inc = integrate_intervals(lambda s: np.concatenate(model.full(s)[4:], axis=1), tg, 4, model.breakpoints)
    dt = np.diff(tg)[:, None]
    N = dt.shape[0]
    bg = np.asarray(gyro_bias_deg_h, float) * DEG_PER_H
    ba = np.asarray(accel_bias_mg, float) * MG
    arw = ARW_DEG_SQRTH * DEG / 60.0
    vrw = VRW_M_S_SQRTH / 60.0
    dth = inc[:, :3] * (1.0 + np.asarray(gyro_sf, float)) + bg * dt + arw * np.sqrt(dt) * rng.standard_normal((N, 3))
    dv = inc[:, 3:] * (1.0 + np.asarray(accel_sf, float)) + ba * dt + vrw * np.sqrt(dt) * rng.standard_normal((N, 3))
    gyro = dth / dt / DEG
    acc = dv / dt / G0
    out_csv = Path(out_csv)
    out_csv.parent.mkdir(parents=True, exist_ok=True)
    data = np.column_stack([tg[1:] + stamp_offset_s, gyro, acc])
    tmp = out_csv.with_suffix(out_csv.suffix + ".tmp")
    np.savetxt(tmp, data, fmt=["%.6f"] + ["%.8e"] * 6, delimiter=",", header="t,gx,gy,gz,ax,ay,az",
               comments="")
    tmp.replace(out_csv)
    full = model.full(tg[1:])
    return {"t": tg[1:], "r_e": full[0], "C_eb": full[3], "n": N, "rate_hz": N / (tg[-1] - tg[0])}


# consumer hand-held class (issue: "a consumer hand-held walk to test on"); each seed draws
# every error from these ranges (magnitude uniform, sign random)
CONSUMER = {"gyro_bias_deg_s": (0.1, 0.3), "accel_bias_mg": (10.0, 30.0), "sf": (0.005, 0.02),
            "cross_deg": (0.5, 1.0), "arw_deg_sqrth": (0.2, 0.5), "vrw_m_s_sqrth": (0.05, 0.2),
            "gyro_bi_deg_s": 0.01, "accel_bi_mg": 0.5, "bi_tau_s": 60.0, "drop_frac": 0.003,
            "sideways": (50.0, 90.0)}
GPST_UNIX = 315964800.0        # 1980-01-06 as Unix seconds (GPST written as Unix seconds, no leap)
MOUNT_RPY_DEG = (180.0, 0.0, 0.0)   # the written IMU axes: body FRD turned by roll 180 (z up)


def _signed(rng, lo_hi, n=3):
    lo, hi = lo_hi
    return rng.uniform(lo, hi, n) * rng.choice([-1.0, 1.0], n)


def _gm(rng, n, dt, sigma, tau):
    """(n, 3) first-order Gauss-Markov sequence on intervals dt (n,), steady sigma."""
    a = np.exp(-dt / tau)
    x = np.empty((n, 3))
    x[0] = sigma * rng.standard_normal(3)
    w = rng.standard_normal((n, 3))
    for k in range(1, n):
        x[k] = a[k] * x[k - 1] + sigma * np.sqrt(1 - a[k] ** 2) * w[k]
    return x


def _tremor(seed):
    """Hand tremor and wander (rad, roll/pitch/yaw): a 9-Hz physiological tremor of
    0.05 deg plus a slow wander (Gaussian-filtered noise, 0.8 deg rms per axis, ~1.5 s
    correlation) at rest, 0.4 of that while walking."""
    from scipy.ndimage import gaussian_filter1d

    def f(ts, w):
        rng = np.random.default_rng([seed, 77])
        n = ts.size
        dtg = float(np.median(np.diff(ts)))
        wn = gaussian_filter1d(rng.standard_normal((n, 3)), 1.5 / dtg, axis=0)
        wn *= 0.8 * np.pi / 180 / np.maximum(wn.std(0), 1e-12)
        ph = rng.uniform(0, 2 * np.pi, 3)
        tr = 0.05 * np.pi / 180 * np.sin(2 * np.pi * 9.0 * ts[:, None] + ph)
        return (1.0 - 0.6 * w[:, None]) * wn + tr
    return f


def _sideways(t_on, t_off, ramp=2.0):
    """Yaw offset (rad) of the device from the walking direction: +90 deg between
    ``t_on`` and ``t_off`` s after the start (2-s ramps), 0 elsewhere."""
    def f(ts):
        up = np.clip((ts - t_on) / ramp, 0, 1)
        down = np.clip((t_off - ts) / ramp, 0, 1)
        x = np.minimum(up, down)
        return 0.5 * np.pi * (3 * x ** 2 - 2 * x ** 3)
    return f


def make_consumer_walk(ubx, out_csv, seed: int = 1, pvt=None):
    """A consumer-grade hand-held walk on the REAL u-blox log's trajectory and times.

    Errors drawn per seed (magnitudes uniform in the ``CONSUMER`` ranges, random signs):
    gyro biases 0.1-0.3 deg/s, accelerometer biases 10-30 mg, scale factors 0.5-2 %,
    cross-axis couplings 0.5-1 deg (all six off-diagonal terms of ``M``), ARW 0.2-0.5
    deg/sqrt(h), VRW 0.05-0.2 m/s/sqrt(h), in-run bias instability (Gauss-Markov, 0.01 deg/s
    and 0.5 mg, tau 60 s); hand tremor and wander in the still spans (:func:`_tremor`, in
    the TRUE attitude, so the gyros see it); the device held sideways (+90 deg yaw) from
    50 to 90 s after the start; irregular 6-9 ms steps; 0.3 % of the samples dropped (the
    row is lost: the next row's rate covers its own interval only). Output: one header
    line ``t,gx,gy,gz,ax,ay,az`` with ``t`` GPST as Unix seconds, gyro rad/s, accelerometer
    g, in IMU axes turned from the body (FRD) by ``MOUNT_RPY_DEG`` (roll 180: z up), i.e.
    ``time_scale = "gpst_unix"``, ``gyro_unit = "rad/s"``, ``accel_unit = "g"``,
    ``mount_rpy = [180, 0, 0]``. Measured model: ``w_imu = C_mb ((I + S + M) w_b + b_g + bi_g)
    + noise``, the same for the specific force.

    Returns the truth at the written sample end times: dict(t GPS s of week (N,), r_e
    (N,3), C_eb (N,3,3) body FRD -> ECEF, errors (the drawn values, SI), n, rate_hz,
    t_walk (GPS s: first NAV-PVT speed above 0.5 m/s))."""
    from deepnav.attitude import dcm_nb_from_euler
    from deepnav.constants import DEG, G0, MG
    from deepnav.trajectory._quadrature import integrate_intervals
    if pvt is None:
        from deepnav.gnss.ubx import read_ubx
        pvt = read_ubx(ubx).pvt
    c = CONSUMER
    rng = np.random.default_rng([seed, 2025])
    model, t0, t1 = walk_truth(pvt, yaw_offset=_sideways(*c["sideways"]), extra_att=_tremor(seed))
    n_est = int((t1 - t0) / 0.006) + 10
    steps = np.where(rng.random(n_est) < 0.8, 0.006, rng.choice([0.007, 0.008, 0.009], n_est))
    tg = t0 + np.concatenate([[0.0], np.cumsum(steps)])
    tg = tg[tg <= t1]
    inc = integrate_intervals(lambda s: np.concatenate(model.full(s)[4:], axis=1), tg, 4, model.breakpoints)
    dt = np.diff(tg)
    N = dt.size
    err = {"gyro_bias": _signed(rng, c["gyro_bias_deg_s"]) * DEG,
           "accel_bias": _signed(rng, c["accel_bias_mg"]) * MG,
           "gyro_sf": _signed(rng, c["sf"]), "accel_sf": _signed(rng, c["sf"]),
           "gyro_cross": _signed(rng, c["cross_deg"], 6) * DEG, "accel_cross": _signed(rng, c["cross_deg"], 6) * DEG,
           "arw": rng.uniform(*c["arw_deg_sqrth"]) * DEG / 60.0, "vrw": rng.uniform(*c["vrw_m_s_sqrth"]) / 60.0}

    def matrix(sf, cross):
        m = np.diag(1.0 + sf)
        m[np.array([0, 0, 1, 1, 2, 2]), np.array([1, 2, 0, 2, 0, 1])] = cross
        return m
    Mg, Ma = matrix(err["gyro_sf"], err["gyro_cross"]), matrix(err["accel_sf"], err["accel_cross"])
    bi_g = _gm(rng, N, dt, c["gyro_bi_deg_s"] * DEG, c["bi_tau_s"])
    bi_a = _gm(rng, N, dt, c["accel_bi_mg"] * MG, c["bi_tau_s"])
    w_b = inc[:, :3] @ Mg.T / dt[:, None] + err["gyro_bias"] + bi_g
    f_b = inc[:, 3:] @ Ma.T / dt[:, None] + err["accel_bias"] + bi_a
    w_b += err["arw"] / np.sqrt(dt)[:, None] * rng.standard_normal((N, 3))
    f_b += err["vrw"] / np.sqrt(dt)[:, None] * rng.standard_normal((N, 3))
    C_mb = dcm_nb_from_euler(*(np.asarray(MOUNT_RPY_DEG) * DEG)).T     # body -> written IMU axes
    gyro, acc = w_b @ C_mb.T, f_b @ C_mb.T / G0
    keep = np.ones(N, bool)
    drop = rng.choice(np.arange(5, N - 5), int(c["drop_frac"] * N), replace=False)
    keep[drop] = False
    week = int(pvt["week"][0]) if "week" in pvt else 2381
    out_csv = Path(out_csv)
    out_csv.parent.mkdir(parents=True, exist_ok=True)
    data = np.column_stack([tg[1:] + GPST_UNIX + week * 604800.0, gyro, acc])[keep]
    tmp = out_csv.with_suffix(out_csv.suffix + ".tmp")
    np.savetxt(tmp, data, fmt=["%.6f"] + ["%.9e"] * 6, delimiter=",", header="t,gx,gy,gz,ax,ay,az", comments="")
    tmp.replace(out_csv)
    full = model.full(tg[1:][keep])
    sp = np.hypot(*np.asarray(pvt["v_e"])[:, :2].T) if "v_e" in pvt else None
    t_walk = float(pvt["sow"][np.argmax(sp > 0.5)]) if sp is not None else float("nan")
    return {"t": tg[1:][keep], "r_e": full[0], "C_eb": full[3], "errors": err, "n": int(keep.sum()),
            "rate_hz": N / (tg[-1] - tg[0]), "t_walk": t_walk, "week": week}


def main(argv=None):
    here = Path(__file__).resolve().parent
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("ubx", nargs="?", default=str(here.parent / ".." / "shared" / "data" / "ubx-2025-08-28"
                                                  / "gnss_1730.ubx"))
    ap.add_argument("out", nargs="?", default=str(here / "out" / "walk_imu.csv"))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--consumer", action="store_true", help="consumer hand-held class (make_consumer_walk)")
    a = ap.parse_args(argv)
    r = (make_consumer_walk if a.consumer else make_walk_imu)(a.ubx, a.out, a.seed)
    print(f"wrote {a.out}: {r['n']} samples, {r['rate_hz']:.1f} Hz mean, GPS sow {r['t'][0]:.3f} .. {r['t'][-1]:.3f}")


if __name__ == "__main__":
    main()
