"""IMU-to-GNSS time offset from the data alone (independent of the navigation filter).

Model and signs
---------------
The IMU log carries stamps ``t_imu`` (after the config's ``time_offset``, if any). The
offset ``d`` is defined by ``t_gnss = t_imu + d``: the sample stamped ``t_imu`` happened at
GNSS time ``t_imu + d`` (``d < 0``: the stamps are late, e.g. a logger that stamps a line
when it receives it). An IMU increment covers ``(t[k-1], t[k]]`` (:class:`ImuLog`), so its
mean rate is placed at the interval middle ``t[k] - dt[k]/2`` -- the filter's own reading
of the log, so that ``d`` is the correction the filter needs.

Two kinematic signals are observable both by the IMU (any attitude, no navigation
solution) and by GNSS (time derivatives of the fixes), both in SI units:

* yaw rate about the local vertical, rad/s, positive clockwise seen from above (about
  NED down). IMU: ``r = w_b . d_b`` with ``w_b = dtheta/dt`` and ``d_b = -f_lp/|f_lp|``
  the down direction in the body frame from the specific force ``f = dv/dt`` low-passed
  over ``tilt_window`` s (a tilt error ``e`` only scales ``r`` by ``cos e``; the earth rate
  component, < 7.3e-5 rad/s, and a gyro bias are constants that the correlation removes
  with the means). GNSS: the course rate ``psi' = (v_N a_E - v_E a_N) / (v_N^2 + v_E^2)``
  of the horizontal velocity (course = atan2(v_E, v_N); the same for a vehicle that
  reverses, and equal to the yaw rate of a vehicle without a changing sideslip), used
  where the horizontal speed exceeds ``min_speed``.
* specific-force magnitude minus g, m/s^2: ``|f_b| - g`` (IMU; rotation invariant) against
  ``|a_n - g_n| - g`` (GNSS, ``a_n`` the NED acceleration of the fixes, ``g_n = (0, 0, g)``):
  ``f = a - g`` holds in any frame, so the two are the same function of time (Coriolis,
  transport rate and the lever-arm terms ``w x (w x l)`` are neglected: < 0.01 m/s^2 for a
  car and a lever of 0.1 m).

GNSS derivatives: positions (``.pos``; preferred -- the drive-0708 ``.pos`` velocities lag
their positions by ~0.13 s, which would bias ``d`` by that lag) are put in a local NED
tangent plane at the first fix, on a uniform grid of the median epoch interval (gaps stay
gaps), velocity and acceleration by central differences (zero phase). Velocities (SPP
Doppler velocities of raw GNSS) are differenced once. Both series are then smoothed by
the same centred Gaussian (``smooth_s`` sigma, zero phase: no lag bias), the IMU one on
its own sample grid.

Estimate: the GNSS series ``y(t_k)`` against the IMU series interpolated at ``t_k - tau``:
with ``y(t) = s(t)`` and ``x(t_imu) = s(t_imu + d)``, ``x(t - tau) = s(t - tau + d)`` equals
``y(t)`` at ``tau = d``. The Pearson correlation ``rho(tau)`` is evaluated on a grid of
``step`` s over ``[-max_offset, max_offset]``; the peak is refined by a parabola through
the three grid values around it (sub-sample). Confidence: the peak correlation ``rho``,
its sharpness ``curvature_per_s2`` (``-rho''`` at the peak) and the bootstrap sigma. Per signal, the uncertainty is a block
bootstrap: the record is cut into ``block_s`` blocks (an eighth of a shorter record, not
below 5 s; blocks without a usable epoch dropped), ``n_boot`` resamples of the blocks
(with replacement) each give a peak, their standard deviation is ``sigma``. The signals
that pass are combined by inverse-variance weighting; ``sigma`` is multiplied by the
Birge ratio ``sqrt(chi^2 / (m - 1))`` when they disagree (m signals). A signal is refused
(reason given) when its GNSS series has too little motion (std below ``min_std``), too few
epochs, a peak correlation below ``min_rho``, a peak on the edge of the search range or a
bootstrap sigma above ``max_sigma``; when no signal is left, ``offset_s`` is None and
``reason`` says why (a static log, a straight drive at constant speed).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["TimeOffsetEstimate", "estimate_time_offset", "gnss_series_from_positions",
           "gnss_series_from_velocities", "imu_series"]

G_NOMINAL = 9.80           # m/s^2; the correlation is insensitive to the exact value (a constant)


@dataclass(frozen=True)
class TimeOffsetEstimate:
    """``offset_s`` (t_gnss = t_imu + offset; None: refused, see ``reason``), ``sigma_s``
    1-sigma; ``signals`` per signal: dict(offset_s, sigma_s, rho, n, ok, reason);
    ``source`` what the GNSS series came from."""

    offset_s: float | None
    sigma_s: float | None
    reason: str = ""
    signals: dict = field(default_factory=dict)
    source: str = ""

    def as_dict(self) -> dict:
        return {"offset_s": self.offset_s, "sigma_s": self.sigma_s, "reason": self.reason,
                "signals": self.signals, "source": self.source}


# ----------------------------------------------------------------------------- helpers
def _gauss_smooth(y, sigma_samples):
    """Centred Gaussian smoothing of ``y`` (N,) or (N,k) with NaN gaps (normalised by the
    weight of the valid samples; a sample whose kernel sees < 50 % valid weight -> NaN)."""
    y = np.asarray(y, float)
    if sigma_samples <= 0.3:
        return y.copy()
    h = int(np.ceil(3 * sigma_samples))
    k = np.exp(-0.5 * (np.arange(-h, h + 1) / sigma_samples) ** 2)
    k /= k.sum()
    one = y.ndim == 1
    Y = y[:, None] if one else y
    out = np.empty_like(Y)
    for j in range(Y.shape[1]):
        v = np.isfinite(Y[:, j])
        num = np.convolve(np.where(v, Y[:, j], 0.0), k, mode="same")
        den = np.convolve(v.astype(float), k, mode="same")
        out[:, j] = np.where(den > 0.5, num / np.maximum(den, 1e-12), np.nan)
    return out[:, 0] if one else out


def _ned_of(r_e):
    """Positions (E,3) ECEF -> NED (m) in the tangent plane at the first finite one."""
    from ..earth import dcm_en_ned, ecef_to_geodetic
    r_e = np.asarray(r_e, float)
    r0 = r_e[np.flatnonzero(np.all(np.isfinite(r_e), 1))[0]]
    lat, lon = ecef_to_geodetic(r0)[:2]
    C = dcm_en_ned(lat, lon)                   # NED -> ECEF
    return (r_e - r0) @ C, C


def _grid(t, X):
    """Epochs ``t`` (E,) onto a uniform grid of the median interval: (tg, Xg with NaN rows
    in the gaps, dt)."""
    t = np.asarray(t, float)
    dt = float(np.median(np.diff(t)))
    if not dt > 0:
        raise ValueError("GNSS epochs are not increasing")
    j = np.rint((t - t[0]) / dt).astype(np.int64)
    tg = t[0] + np.arange(j[-1] + 1) * dt
    Xg = np.full((tg.size,) + X.shape[1:], np.nan)
    Xg[j] = X
    return tg, Xg, dt


def _signals_from_va(tg, v, a, min_speed):
    """(course rate rad/s, |a - g| - g m/s^2) at the grid times from NED v, a."""
    sp2 = v[:, 0] ** 2 + v[:, 1] ** 2
    with np.errstate(invalid="ignore", divide="ignore"):
        yaw = (v[:, 0] * a[:, 1] - v[:, 1] * a[:, 0]) / sp2
    yaw[~(sp2 > min_speed ** 2)] = np.nan
    fmag = np.linalg.norm(a - np.array([0.0, 0.0, G_NOMINAL]), axis=1) - G_NOMINAL
    return {"yaw_rate": yaw, "specific_force": fmag}


def gnss_series_from_positions(t, r_e, smooth_s: float = 0.3, min_speed: float = 2.0):
    """GNSS series (module doc) from fixes at ``t`` (E,) s, ``r_e`` (E,3) ECEF m (NaN rows:
    no fix): ``(tg, {"yaw_rate": rad/s, "specific_force": m/s^2})`` on the epoch grid."""
    ok = np.all(np.isfinite(r_e), 1)
    t, r_e = np.asarray(t, float)[ok], np.asarray(r_e, float)[ok]
    n, _ = _ned_of(r_e)
    tg, p, dt = _grid(t, n)
    v = np.full_like(p, np.nan)
    a = np.full_like(p, np.nan)
    v[1:-1] = (p[2:] - p[:-2]) / (2 * dt)
    a[1:-1] = (p[2:] - 2 * p[1:-1] + p[:-2]) / dt ** 2
    s = smooth_s / dt
    return tg, _signals_from_va(tg, _gauss_smooth(v, s), _gauss_smooth(a, s), min_speed)


def gnss_series_from_velocities(t, r_e, v_e, smooth_s: float = 0.3, min_speed: float = 2.0):
    """GNSS series from velocities ``v_e`` (E,3) ECEF m/s at ``t`` (Doppler / SPP velocities,
    instantaneous at their tags); ``r_e`` only orients the NED frame."""
    ok = np.all(np.isfinite(v_e), 1) & np.all(np.isfinite(r_e), 1)
    t, r_e, v_e = np.asarray(t, float)[ok], np.asarray(r_e, float)[ok], np.asarray(v_e, float)[ok]
    _, C = _ned_of(r_e)
    tg, vg, dt = _grid(t, v_e @ C)
    a = np.full_like(vg, np.nan)
    a[1:-1] = (vg[2:] - vg[:-2]) / (2 * dt)
    s = smooth_s / dt
    return tg, _signals_from_va(tg, _gauss_smooth(vg, s), _gauss_smooth(a, s), min_speed)


def imu_series(log, smooth_s: float = 0.3, tilt_window: float = 10.0):
    """IMU series (module doc): ``(t_mid (N,), {"yaw_rate": rad/s, "specific_force": m/s^2})``
    at the interval middles of ``log`` (:class:`~deepnav.io.imu_readers.ImuLog`)."""
    dt = np.asarray(log.intervals, float)
    t_mid = np.asarray(log.t, float) - 0.5 * dt
    w = log.dtheta_b / dt[:, None]
    f = log.dv_b / dt[:, None]
    rate = 1.0 / float(np.median(dt))
    s = smooth_s * rate
    f_lp = _gauss_smooth(f, tilt_window * rate / 2.0)
    d_b = -f_lp / np.linalg.norm(f_lp, axis=1)[:, None]
    yaw = _gauss_smooth(np.einsum("ij,ij->i", w, d_b), s)
    fmag = _gauss_smooth(np.linalg.norm(f, axis=1), s) - G_NOMINAL
    return t_mid, {"yaw_rate": yaw, "specific_force": fmag}


# ----------------------------------------------------------------------------- estimator
MIN_BLOCK_S = 5.0
_MIN_STD = {"yaw_rate": np.deg2rad(1.0), "specific_force": 0.1}     # rad/s, m/s^2


def _peak(rho, taus):
    """Grid argmax refined by a parabola; (tau, rho_peak, on_edge)."""
    i = int(np.nanargmax(rho))
    if i == 0 or i == rho.size - 1:
        return float(taus[i]), float(rho[i]), True
    y0, y1, y2 = rho[i - 1], rho[i], rho[i + 1]
    den = y0 - 2 * y1 + y2
    dl = 0.5 * (y0 - y2) / den if den < 0 else 0.0
    return float(taus[i] + dl * (taus[1] - taus[0])), float(y1 - 0.25 * (y0 - y2) * dl), False


def _corr_from_moments(M):
    """Pearson correlation from summed moments (..., 6) = n, Sx, Sy, Sxx, Syy, Sxy."""
    n, sx, sy, sxx, syy, sxy = np.moveaxis(M, -1, 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        cov = sxy - sx * sy / n
        vx = sxx - sx * sx / n
        vy = syy - sy * sy / n
        return cov / np.sqrt(vx * vy)


def _one_signal(name, tg, y, ti, x, taus, block_s, n_boot, rng, min_rho, max_sigma, min_n):
    okx = np.isfinite(x)
    ti, x = ti[okx], x[okx]
    # epochs whose shifted IMU time stays inside the IMU record for every tau
    m = np.isfinite(y) & (tg - taus[-1] >= ti[0]) & (tg - taus[0] <= ti[-1])
    out = {"n": int(m.sum()), "ok": False}
    if m.sum() < min_n:
        return {**out, "reason": f"only {int(m.sum())} usable GNSS epochs (< {min_n})"}
    t, yy = tg[m], y[m]
    sd = float(np.std(yy))
    out["gnss_std"] = sd
    if sd < _MIN_STD[name]:
        return {**out, "reason": f"too little motion: GNSS {name} std {sd:.3g} < {_MIN_STD[name]:.3g} (SI)"}
    X = np.stack([np.interp(t - tau, ti, x) for tau in taus])       # (n_tau, n)
    # bootstrap blocks: block_s, shortened to an eighth of a short record (not below 5 s, a
    # few correlation times of the manoeuvres); blocks without a usable epoch dropped
    bs = min(block_s, max(MIN_BLOCK_S, (t[-1] - t[0]) / 8.0))
    _, blk = np.unique(np.floor((t - t[0]) / bs).astype(np.int64), return_inverse=True)
    blk = blk.ravel()
    nb = int(blk.max()) + 1
    B = np.zeros((t.size, nb))
    B[np.arange(t.size), blk] = 1.0                                 # epoch -> block (one-hot)
    yb = np.broadcast_to(np.stack([np.ones_like(yy), yy, yy * yy]) @ B, (taus.size, 3, nb))
    Mb = np.stack([yb[:, 0], X @ B, yb[:, 1], (X * X) @ B, yb[:, 2], (X * yy) @ B], -1)   # (n_tau, nb, 6)
    rho = _corr_from_moments(Mb.sum(1))
    tau, rpk, edge = _peak(rho, taus)
    out.update(offset_s=tau, rho=rpk, blocks=nb, block_s=bs)
    i = int(np.nanargmax(rho))
    if 0 < i < rho.size - 1:                    # peak sharpness: -d2 rho / d tau2 (1/s^2)
        out["curvature_per_s2"] = float(-(rho[i - 1] - 2 * rho[i] + rho[i + 1]) / (taus[1] - taus[0]) ** 2)
    rmin = float(np.nanmin(rho))
    out.update(rho_min=rmin, tau_rho_min=float(taus[int(np.nanargmin(rho))]))
    if rpk < min_rho and rmin < -min_rho:        # a mirrored axis set flips w . d_b (w is a pseudovector)
        return {**out, "reason": f"peak correlation {rpk:.2f} < {min_rho:g}, but ANTI-correlated (rho {rmin:.2f} "
                                 f"at {taus[int(np.nanargmin(rho))]:+.2f} s): a mirrored IMU axis set or a gyro "
                                 f"of the wrong sign?"}
    if edge:
        return {**out, "reason": f"correlation peak on the edge of the search range (+-{taus[-1]:g} s)"}
    if rpk < min_rho:
        return {**out, "reason": f"peak correlation {rpk:.2f} < {min_rho:g}"}
    if nb < 4:
        return {**out, "reason": f"record too short for the bootstrap ({nb} blocks of {bs:.3g} s)"}
    W = rng.multinomial(nb, np.full(nb, 1.0 / nb), size=n_boot).astype(float)   # (B, nb)
    rb = _corr_from_moments(np.einsum("bk,tkm->btm", W, Mb))         # (B, n_tau)
    est = np.array([_peak(r, taus)[0] for r in rb if np.any(np.isfinite(r))])
    sig = float(np.std(est, ddof=1))
    # grid resolution floor (parabolic interpolation of a sampled curve)
    sig = max(sig, 0.1 * (taus[1] - taus[0]))
    out["sigma_s"] = sig
    if sig > max_sigma:
        return {**out, "reason": f"peak at a further {tau:+.3f} s (rho {rpk:.2f}) but bootstrap sigma {sig:.3f} s > "
                                 f"{max_sigma:g} s ({nb} blocks)"}
    out["ok"] = True
    out["reason"] = ""
    return out


def estimate_time_offset(log, t_gnss, r_e=None, v_e=None, *, use="positions", max_offset: float = 2.0,
                         step: float = 0.01, smooth_s: float = 0.3, tilt_window: float = 10.0,
                         min_speed: float = 2.0, block_s: float = 20.0, n_boot: int = 200,
                         min_rho: float = 0.5, max_sigma: float = 0.1, min_n: int = 30,
                         seed: int = 0) -> TimeOffsetEstimate:
    """Offset ``d`` (s) with ``t_gnss = t_imu + d`` between the stamps of ``log`` (an
    :class:`~deepnav.io.imu_readers.ImuLog`, body axes any, ``t`` GPS seconds of week) and
    GNSS fixes at ``t_gnss`` (E,) of the same week: ``r_e`` (E,3) ECEF antenna positions,
    ``v_e`` (E,3) ECEF velocities. ``use = 'positions'`` differentiates the positions
    (RTK/PPP ``.pos``), ``'velocities'`` the velocities (Doppler SPP). Model, signals,
    uncertainty and refusals: module doc. Returns a :class:`TimeOffsetEstimate`."""
    if use == "positions":
        if r_e is None:
            raise ValueError("use='positions' needs r_e")
        tg, ys = gnss_series_from_positions(t_gnss, r_e, smooth_s, min_speed)
        src = "differenced GNSS positions"
    elif use == "velocities":
        if v_e is None or r_e is None:
            raise ValueError("use='velocities' needs r_e and v_e")
        tg, ys = gnss_series_from_velocities(t_gnss, r_e, v_e, smooth_s, min_speed)
        src = "GNSS velocities"
    else:
        raise ValueError(f"use must be 'positions' or 'velocities', got {use!r}")
    ti, xs = imu_series(log, smooth_s, tilt_window)
    n_tau = int(round(max_offset / step))
    taus = np.arange(-n_tau, n_tau + 1) * step
    rng = np.random.default_rng(seed)
    sig = {k: _one_signal(k, tg, ys[k], ti, xs[k], taus, block_s, n_boot, rng, min_rho, max_sigma, min_n)
           for k in ("yaw_rate", "specific_force")}
    good = [s for s in sig.values() if s["ok"]]
    if not good:
        why = "; ".join(f"{k}: {s['reason']}" for k, s in sig.items())
        return TimeOffsetEstimate(None, None, f"motion too poor to tell the time offset ({why})", sig, src)
    w = np.array([1.0 / s["sigma_s"] ** 2 for s in good])
    d = np.array([s["offset_s"] for s in good])
    mean = float(np.sum(w * d) / w.sum())
    sigma = float(1.0 / np.sqrt(w.sum()))
    if len(good) > 1:
        chi2 = float(np.sum(w * (d - mean) ** 2))
        sigma *= max(1.0, np.sqrt(chi2 / (len(good) - 1)))
    return TimeOffsetEstimate(mean, sigma, "", sig, src)


# ----------------------------------------------------------------------------- process use
WARN_SIGMAS = 3.0          # summary warning: |estimate - configured| > 3 sigma ...
WARN_MIN_S = 0.02          # ... and > 20 ms


def _in_windows(t, windows):
    m = np.zeros(np.shape(t), bool)
    for a, b in windows:
        m |= (t >= a) & (t <= b)
    return m


def process_time_offset(cfg, log, gnss, spp, ge, pos_in):
    """The estimate of ``deepnav process`` (:func:`deepnav.process.run.process`): the offset
    left on ``log`` as loaded (stamps + configured ``time_offset``) from the ``.pos``
    positions (``pos_in``; ``gnss`` a :class:`~deepnav.process.loading.FixSolution`) or the
    SPP velocities (Doppler; ``spp`` rows = epochs ``ge`` of ``gnss``), GNSS epochs inside
    the outage windows left out (no GNSS information enters a window). Returns ``(log,
    info)``: with ``[imu] time_offset = "auto"`` and an estimate, ``log`` with the estimate
    added to its stamps; ``info["time_offset"]`` (configured, estimated total = configured +
    residual, sigma, per-signal details, ``applied_s``) and, where they disagree (> 3 sigma
    and > 20 ms) or auto has no estimate, ``info["warning_time_offset"]``."""
    import dataclasses

    auto = bool(getattr(cfg.imu, "time_offset_auto", False))
    # not written in the config: the estimate is applied where the data show one (> 3 sigma
    # and > 20 ms), said on the summary line; a written value is kept (a warning if they differ)
    default = not auto and "imu.time_offset" not in getattr(cfg, "explicit", frozenset({"imu.time_offset"}))
    conf = 0.0 if auto else float(cfg.imu.time_offset)
    win = cfg.outage.all_windows()
    if pos_in:
        t = np.asarray(gnss.sow, float)
        r = np.where((np.asarray(gnss.valid, bool) & ~_in_windows(t, win))[:, None], gnss.r_e, np.nan)
        args = dict(r_e=r, use="positions")
    else:
        t = np.asarray(gnss.sow, float)[ge]
        keep = ~_in_windows(t, win)
        v = np.where(keep[:, None], spp.v_e, np.nan)
        r = np.where(keep[:, None], spp.r_e, np.nan)
        args = dict(r_e=r, v_e=v, use="velocities") if np.isfinite(v).all(1).sum() >= 10 else \
            dict(r_e=r, use="positions")
    try:
        est = estimate_time_offset(log, t, **args)
    except (ValueError, IndexError) as e:       # too few fixes to build the series
        est = TimeOffsetEstimate(None, None, f"no GNSS series ({e})")
    d = est.as_dict()
    d.update(configured=("auto" if auto else conf), estimated_s=(None if est.offset_s is None else conf + est.offset_s),
             applied_s=0.0, default=default)
    info = {"time_offset": d}
    if pos_in and est.offset_s is not None and np.isfinite(gnss.v_e).all(1).sum() >= min(30, len(t)):
        # the .pos velocities against the positions: their lag (the velocity at tag t describes
        # t - lag; drive-0708: 0.13 s), what [gnss] vel_lag compensates
        ev = estimate_time_offset(log, t, r, np.where(np.isfinite(r), gnss.v_e, np.nan), use="velocities")
        if ev.offset_s is not None:
            lag, sl = ev.offset_s - est.offset_s, float(np.hypot(ev.sigma_s, est.sigma_s))
            vl = float(getattr(cfg.gnss, "vel_lag", 0.0))
            d["pos_velocity_lag_s"], d["pos_velocity_lag_sigma_s"] = lag, sl
            if getattr(cfg.gnss, "use_vel", False) and abs(lag - vl) > WARN_SIGMAS * sl and abs(lag - vl) > WARN_MIN_S:
                info["warning_pos_velocity_lag"] = (
                    f"the .pos velocities lag their positions by {lag:.3f} +- {sl:.3f} s (IMU correlation), "
                    f"[gnss] vel_lag = {vl:g} s: set vel_lag = \"{lag:.2f} s\" or use_vel = false")
    if est.offset_s is None:
        if auto:
            info["warning_time_offset"] = (f"[imu] time_offset = \"auto\": no estimate ({est.reason}); the stamps are "
                                           f"used as they are (offset 0 s)")
        return log, info
    significant = abs(est.offset_s) > WARN_SIGMAS * est.sigma_s and abs(est.offset_s) > WARN_MIN_S
    if auto or (default and significant):
        d["applied_s"] = est.offset_s
        log = dataclasses.replace(log, t=log.t + est.offset_s)
    elif significant:
        info["warning_time_offset"] = (
            f"the IMU time offset estimated from the data ({conf + est.offset_s:+.3f} +- {est.sigma_s:.3f} s, "
            f"{est.source}) differs from the configured {conf:+.3f} s by {est.offset_s:+.3f} s (> {WARN_SIGMAS:g} "
            f"sigma): set [imu] time_offset = \"{conf + est.offset_s:.3f} s\" or \"auto\"")
    return log, info


def summary_line(d: dict) -> str:
    """The summary line of ``info["time_offset"]``."""
    c = d.get("configured")
    cs = "auto" if c == "auto" else f"{c:+.3f} s" + (" (not set: the estimate applies where significant)"
                                                     if d.get("default") else "")
    if d.get("estimated_s") is None:
        return f"  IMU time offset: configured {cs}, not estimated from the data: {d.get('reason')}"
    parts = [f"{k.replace('_', ' ')} {s['offset_s'] + (0.0 if c == 'auto' else c):+.3f} +- {s['sigma_s']:.3f} s, "
             f"rho {s['rho']:.3f}" for k, s in d.get("signals", {}).items() if s.get("ok")]
    line = (f"  IMU time offset: configured {cs}, estimated from the data {d['estimated_s']:+.3f} +- "
            f"{d['sigma_s']:.3f} s{' (applied)' if d.get('applied_s') else ''} ({'; '.join(parts)}; {d.get('source')})")
    if "pos_velocity_lag_s" in d:
        line += (f"\n  .pos velocities lag their positions by {d['pos_velocity_lag_s']:+.3f} +- "
                 f"{d['pos_velocity_lag_sigma_s']:.3f} s (IMU correlation; " +
                 ("compensated: [gnss] vel_lag not set)" if d.get("vel_lag_applied_s") is not None
                  else "[gnss] vel_lag compensates it)"))
    return line
