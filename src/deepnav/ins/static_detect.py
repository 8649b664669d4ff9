"""Still / static detection from the IMU alone (windowed GLRT on accelerometer and gyro).

Signals and frames
------------------
Per sample ``k`` (interval ``dt_k``): specific force ``f_k = dv_k / dt_k`` (m/s^2) and
angular rate ``w_k = dtheta_k / dt_k`` (rad/s), body axes (any; the test is invariant to
the axis convention). Declared per-sample white-noise sigmas ``s_a[j]`` (m/s^2) and
``s_g[j]`` (rad/s), axis j; from densities ``s = density * sqrt(rate)`` (VRW in
m/s/sqrt(s), ARW in rad/sqrt(s)).

Hypothesis H0 (still) over a window of W samples
------------------------------------------------
The device does not move: ``f_k = f0 + n_a``, ``w_k = w0 + n_g`` with constant unknown
``f0`` (gravity reaction in body axes, plus accelerometer bias) and ``w0`` (Earth rate plus
gyro bias), white Gaussian noise. The generalized likelihood ratio with ``f0``, ``w0``
replaced by their window means ``f_bar``, ``w_bar`` (SHOE detector of Skog et al. 2010 in
its variance form) is::

    T = sum_k sum_j (f_kj - f_bar_j)^2 / s_a[j]^2 + sum_k sum_j (w_kj - w_bar_j)^2 / s_g[j]^2

which under H0 is chi-square with ``6 (W - 1)`` degrees of freedom. A window is
*consistent with still* when ``T <= chi2.isf(p_fa, 6 (W - 1))`` (``p_fa``: probability that
a still window is called moving) **and** its means are plausible for a device at rest:

    | |f_bar| - g | <= g_tol + 3 |s_a| / sqrt(W)     (g: local gravity, g_tol: accel bias
                                                     and scale allowance, m/s^2)
    | w_bar - w_ref | <= rate_tol + 3 |s_g| / sqrt(W) (w_ref: known rate offset, default 0;
                                                     rate_tol: gyro bias + Earth rate, rad/s)

The mean tests catch what the variance cannot: a slow steady rotation, an accelerating
start. A vehicle moving at constant velocity on a perfectly smooth road is
indistinguishable from rest for any IMU-only detector (its vibration usually gives it away).

Two levels
----------
* ``static``: the declared sensor noise only. A window that passes is genuinely at rest
  (a table, a parked car): its mean rate may initialise the gyro bias
  (:func:`span_means`).
* ``still``: the same test with the sigmas inflated by a hand-held allowance,
  ``s^2 -> s^2 + sway^2`` (per-sample tremor of a hand holding the device, m/s^2 and
  rad/s), and ``rate_tol`` by ``sway_rate_tol``. A hand-held device held still passes:
  zero-velocity and zero-angular-rate updates with a measurement noise that covers the
  tremor are valid there, but its mean rate contains the hand's slow rotation and must
  not set the gyro bias.

Per-sample flags: sample k carries the verdict of the window centred on it (windows
shifted inward at the ends of the record); spans are runs of flagged samples at least
``min_span_s`` long, as ``[start, stop)`` sample indices. Implementation: cumulative sums,
``sum (x - x_bar)^2 = sum x^2 - (sum x)^2 / W`` on data centred by the record median
(for round-off), O(N).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

from ..io.errors import InputError

__all__ = ["StaticDetectorConfig", "StaticDetection", "detect_static", "spans_of", "span_means",
           "window_statistic", "noise_floor"]


def _axis3(x, name):
    a = np.broadcast_to(np.asarray(x, dtype=float), (3,)).copy()
    if not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise InputError("<static detector>", None, name, f"must be finite and > 0, got {x!r}")
    return a


@dataclass(frozen=True)
class StaticDetectorConfig:
    """Detector settings (SI; module doc for the equations).

    ``accel_sigma`` (m/s^2) and ``gyro_sigma`` (rad/s): per-sample white-noise sigmas, a
    scalar or one per axis (:meth:`from_densities` converts VRW / ARW densities);
    ``window_s`` s; ``p_fa`` false-alarm probability per window; ``g`` local gravity m/s^2
    (None: skip the magnitude test); ``g_tol`` m/s^2; ``rate_tol`` rad/s (mean-rate bound:
    gyro bias + Earth rate); ``w_ref`` (3,) rad/s known rate offset; ``sway_accel`` m/s^2,
    ``sway_gyro`` rad/s per-sample hand-held allowance of the ``still`` level,
    ``sway_rate_tol`` rad/s its extra mean-rate allowance; ``min_span_s`` s."""

    accel_sigma: object = 0.05
    gyro_sigma: object = 0.005
    window_s: float = 1.0
    p_fa: float = 1e-3
    g: float | None = None
    g_tol: float = 0.3
    rate_tol: float = 0.02
    w_ref: tuple = (0.0, 0.0, 0.0)
    sway_accel: float = 0.05
    sway_gyro: float = 0.01
    sway_rate_tol: float = 0.03
    min_span_s: float = 1.0

    @classmethod
    def from_densities(cls, vrw, arw, rate_hz, **kw) -> "StaticDetectorConfig":
        """Per-sample sigmas from white-noise densities: ``vrw`` m/s/sqrt(s) (= m/s^2/sqrt(Hz)),
        ``arw`` rad/sqrt(s); ``s = density sqrt(rate_hz)`` (the mean of white noise over
        ``1/rate`` s)."""
        r = math.sqrt(float(rate_hz))
        return cls(accel_sigma=np.asarray(vrw, float) * r, gyro_sigma=np.asarray(arw, float) * r, **kw)


@dataclass(frozen=True, eq=False)
class StaticDetection:
    """Per-sample results (N,): ``stat`` T / dof of the static level (1 on average when
    still), ``static``, ``still`` flags; spans (K, 2) int ``[start, stop)`` of each level;
    ``threshold`` the chi-square bound of T / dof; ``dof`` per window; ``window`` samples."""

    stat: np.ndarray
    static: np.ndarray
    still: np.ndarray
    static_spans: np.ndarray
    still_spans: np.ndarray
    threshold: float
    dof: int
    window: int


def spans_of(flags, min_len: int = 1) -> np.ndarray:
    """(K, 2) int ``[start, stop)`` runs of True in ``flags`` at least ``min_len`` long."""
    f = np.asarray(flags, bool)
    d = np.diff(np.concatenate([[0], f.astype(np.int8), [0]]))
    s, e = np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]
    keep = (e - s) >= max(1, int(min_len))
    return np.stack([s[keep], e[keep]], axis=1).astype(np.int64).reshape(-1, 2)


def _window_sums(x, W):
    """Sums over the W-sample window centred on each sample (shifted inward at the ends):
    (sum x (N,3), sum x^2 (N,3)), x centred by its median."""
    n = len(x)
    c = x - np.median(x, axis=0)
    S1 = np.concatenate([np.zeros((1, 3)), np.cumsum(c, axis=0)])
    S2 = np.concatenate([np.zeros((1, 3)), np.cumsum(c * c, axis=0)])
    a = np.clip(np.arange(n) - W // 2, 0, max(n - W, 0))
    b = a + W
    s1 = S1[b] - S1[a]
    s2 = S2[b] - S2[a]
    mean = s1 / W + np.median(x, axis=0)
    return s2 - s1 * s1 / W, mean


def window_statistic(f, w, W, s_a, s_g):
    """(T (N,), f_bar (N,3), w_bar (N,3)) of the centred W-sample windows for per-sample
    specific force ``f`` (N,3) m/s^2 and rate ``w`` (N,3) rad/s, sigmas (3,)."""
    va, fm = _window_sums(f, W)
    vg, wm = _window_sums(w, W)
    T = np.sum(va / np.asarray(s_a) ** 2, axis=1) + np.sum(vg / np.asarray(s_g) ** 2, axis=1)
    return np.maximum(T, 0.0), fm, wm


def detect_static(dtheta_b, dv_b, dt, config: StaticDetectorConfig = StaticDetectorConfig()
                  ) -> StaticDetection:
    """Windowed still/static test (module doc) on increments ``dtheta_b``, ``dv_b`` (N,3)
    rad, m/s over intervals ``dt`` (N,) s (or a scalar). Raises InputError for shapes,
    non-finite data or a window shorter than 2 samples / longer than the record."""
    cfg = config
    dth = np.asarray(dtheta_b, dtype=float)
    dvv = np.asarray(dv_b, dtype=float)
    n = len(dth)
    dts = np.broadcast_to(np.asarray(dt, dtype=float), (n,))
    if dth.shape != (n, 3) or dvv.shape != (n, 3):
        raise InputError("<static detector>", None, "increments",
                         f"shapes {dth.shape}, {dvv.shape}; expected (N,3)")
    if not (np.all(np.isfinite(dth)) and np.all(np.isfinite(dvv)) and np.all(dts > 0)):
        raise InputError("<static detector>", None, "increments", "non-finite value or dt <= 0")
    s_a = _axis3(cfg.accel_sigma, "accel_sigma")
    s_g = _axis3(cfg.gyro_sigma, "gyro_sigma")
    rate = 1.0 / float(np.median(dts))
    W = int(round(cfg.window_s * rate))
    if W < 2 or W > n:
        raise InputError("<static detector>", None, "window_s",
                         f"{cfg.window_s} s is {W} samples; need 2 <= W <= N = {n}")
    if not (0.0 < cfg.p_fa < 1.0):
        raise InputError("<static detector>", None, "p_fa", f"must be in (0, 1), got {cfg.p_fa}")
    f = dvv / dts[:, None]
    w = dth / dts[:, None]
    dof = 6 * (W - 1)
    thr = float(chi2.isf(cfg.p_fa, dof))
    w_ref = np.asarray(cfg.w_ref, dtype=float)
    min_len = int(round(cfg.min_span_s * rate))

    def level(sa, sg, rate_tol):
        T, fm, wm = window_statistic(f, w, W, sa, sg)
        ok = T <= thr
        if cfg.g is not None:
            ok &= np.abs(np.linalg.norm(fm, axis=1) - cfg.g) <= (
                cfg.g_tol + 3.0 * np.linalg.norm(sa) / math.sqrt(W))
        ok &= np.linalg.norm(wm - w_ref, axis=1) <= rate_tol + 3.0 * np.linalg.norm(sg) / math.sqrt(W)
        return T, ok

    T, static = level(s_a, s_g, cfg.rate_tol)
    _, still = level(np.sqrt(s_a ** 2 + cfg.sway_accel ** 2), np.sqrt(s_g ** 2 + cfg.sway_gyro ** 2),
                     cfg.rate_tol + cfg.sway_rate_tol)
    still |= static
    return StaticDetection(T / dof, static, still, spans_of(static, min_len), spans_of(still, min_len),
                           thr / dof, dof, W)


def span_means(dtheta_b, dv_b, dt, spans):
    """Mean rate (3,) rad/s and specific force (3,) m/s^2 pooled over ``spans`` (K,2)
    ``[start, stop)`` (sum of increments / sum of dt), and the total time (s). Raises
    ValueError for no span. For gyro-bias initialisation use the ``static`` spans only."""
    sp = np.asarray(spans, dtype=np.int64).reshape(-1, 2)
    if sp.size == 0:
        raise ValueError("span_means: no span")
    dts = np.broadcast_to(np.asarray(dt, dtype=float), (len(dtheta_b),))
    th = np.zeros(3)
    v = np.zeros(3)
    T = 0.0
    for a, b in sp:
        th += np.asarray(dtheta_b[a:b]).sum(0)
        v += np.asarray(dv_b[a:b]).sum(0)
        T += float(dts[a:b].sum())
    return th / T, v / T, T


def mean_rate_sigma(dtheta_b, dt, spans, window_s: float = 1.0) -> np.ndarray:
    """Honest 1-sigma (3,) rad/s of the pooled mean rate of ``spans`` as a gyro-bias
    estimate, from the data themselves: a hand-held device "at rest" turns slowly, and
    that rotation, not the white noise, limits the mean. Per span of length ``T_s`` the
    integrated rate minus its mean, ``theta(t) = sum (w_k - w_bar) dt_k``, is the attitude
    wander about a constant-rate line; its bias error is taken as ``3 rms(theta) / T_s``
    (a stationary wander of rms ``a`` leaves a bridge of rms ~1.29 a and a mean-rate error
    of std ~1.41 a / T_s; the factor 3 also covers the draw-to-draw spread of ``rms(theta)``:
    over 200 simulated hand wanders of 0.8 deg with 1.5-s correlation the error / sigma rms
    is about 1, tests/process/test_presets.py), and by the
    spread of the ``window_s`` window means, ``std_w / sqrt(n_w)``; the larger of the two
    is taken per span and the spans are pooled by their lengths (inverse variance). For a
    white-noise-only record both are of order ``ARW / sqrt(T_s)``."""
    sp = np.asarray(spans, dtype=np.int64).reshape(-1, 2)
    dts = np.broadcast_to(np.asarray(dt, dtype=float), (len(dtheta_b),))
    info = np.zeros(3)
    for a, b in sp:
        if b - a < 4:
            continue
        d = np.asarray(dtheta_b[a:b], float)
        tt = dts[a:b]
        Ts = float(tt.sum())
        wbar = d.sum(0) / Ts
        th = np.cumsum(d - wbar * tt[:, None], axis=0)
        s1 = 3.0 * np.sqrt(np.mean(th ** 2, axis=0)) / Ts
        W = max(2, int(round(window_s / float(np.median(tt)))))
        m = (b - a) // W
        if m >= 2:
            wm = d[: m * W].reshape(m, W, 3).sum(1) / tt[: m * W].reshape(m, W).sum(1)[:, None]
            s2 = wm.std(axis=0, ddof=1) / np.sqrt(m)
        else:
            s2 = np.zeros(3)
        s = np.maximum(np.maximum(s1, s2), 1e-12)
        info += 1.0 / s ** 2
    if not np.any(info > 0):
        return np.full(3, np.inf)
    return 1.0 / np.sqrt(info)


def noise_floor(dtheta_b, dv_b, dt, window_s: float = 1.0, quantile: float = 0.1):
    """Per-axis per-sample sigmas ``(s_a (3,) m/s^2, s_g (3,) rad/s)`` as the ``quantile`` of
    the standard deviations of consecutive ``window_s`` windows: a declaration of the noise
    *including the platform's vibration* (engine running, building sway) when no data sheet
    describes it. It assumes the record is still for more than ``quantile`` of its windows."""
    dts = np.broadcast_to(np.asarray(dt, dtype=float), (len(dtheta_b),))
    W = max(2, int(round(window_s / float(np.median(dts)))))
    m = len(dts) // W
    if m < 1:
        raise ValueError(f"noise_floor: record shorter than one {window_s} s window")
    f = (np.asarray(dv_b)[: m * W] / dts[: m * W, None]).reshape(m, W, 3)
    w = (np.asarray(dtheta_b)[: m * W] / dts[: m * W, None]).reshape(m, W, 3)
    return (np.quantile(f.std(axis=1, ddof=1), quantile, axis=0),
            np.quantile(w.std(axis=1, ddof=1), quantile, axis=0))
