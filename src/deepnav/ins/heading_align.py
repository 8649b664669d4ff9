"""In-motion heading alignment with the heading unknown (0-360 deg, no prior): a Gaussian sum
of small EKFs over yaw hypotheses, driven by the IMU and updated with GNSS velocity.

Frames
------
* ``n``: local-level NED; ``b``: IMU body axes; ``C_nb``: ``v_n = C_nb v_b``.
* ``m``: the *yaw-free* level frame. The attitude ``C_mb`` is integrated from the gyros
  from a levelled start ``C_mb(t0) = C_nb(roll0, pitch0, yaw = 0)`` with
  ``C_mb <- C_mb exp([dtheta' x])`` (coning-corrected increments, Earth and transport rate
  ignored: the frame ``m`` would need the unknown azimuth to remove them; they tilt it by
  at most ``W_E = 7.3e-5`` rad/s, 0.25 deg/min, less than a MEMS gyro bias). Then
  ``C_nb(t) = R3(psi(t)) C_mb(t)`` with ``R3(psi)`` the rotation about down by ``psi``:
  ``psi`` is the (slowly varying) azimuth of ``m`` in ``n``, the unknown of the search.

Per hypothesis (one EKF, state ``x = [v_N, v_E, psi, b_gz, a_x, a_y, c_N, c_E]``)
---------------------------------------------------------------------------------
``v`` horizontal velocity (m/s, NED); ``psi`` rad; ``b_gz`` the gyro error about the
vertical (rad/s, measured minus true: the frame ``m`` turns by ``+b_gz`` per second, so
``psi`` drifts as ``dpsi/dt = -b_gz``); ``a`` (m/s^2) the horizontal accelerometer error in
body axes x, y (bias plus the part of the levelling error fixed to the body); ``c``
(m/s^2) a horizontal specific-force error fixed to the level frame (levelling error
``g phi`` and the frame drift). Horizontal velocity::

    dv/dt = R(psi) ( [C_mb f_b]_h - [C_mb]_hh a ) - c        R(psi) = [[cos, -sin], [sin, cos]]

Over an interval of IMU samples k (duration T, ``tau_k`` time since its start) with the
sums ``du = sum [C_mb dv'_k]_h`` (sculling-corrected), ``A = sum [C_mb]_hh dt_k`` and
``B = sum tau_k [C_mb dv'_k]_h``, to first order in ``b_gz``::

    v+   = v + R(psi) (du - A a) - b_gz R'(psi) B - c T          (R' = dR/dpsi)
    psi+ = psi - b_gz T;  b_gz, a, c: random walks

and its Jacobian ``F`` (rows v: ``[I, R'(du - A a), -R' B, -R A, -T I]``). Process noise:
``Q_v = vrw^2 T I + q_a T^3/3``, ``Q_psi = arw^2 T``, ``Q_bgz = q_g T``, ``Q_a = q_a T`` and
``Q_c = (q_a + (g s_gh)^2 tau_t) T``: the horizontal gyro bias ``s_gh`` tilts the frame ``m``
at a steady rate, so ``c`` ramps by ``g s_gh`` per second in a direction that turns with the
body; a random walk of that density matches the ramp's spread after ``tau_t`` seconds (an
approximation that keeps the state small; the ramp itself is not estimated). Turns add
the gyro scale-factor and misalignment errors as independent increments per step:
``Q_psi += (s_sf |dpsi|)^2`` (``|dpsi|`` the rotation about the vertical in the step) and
``Q_c += (g s_mis |dtheta|)^2`` (the tilt a misaligned gyro gives over a rotation
``|dtheta|``).
Measurement: GNSS horizontal velocity ``z = v + w``, ``H = [I2, 0]``, ``R = sigma_v^2 I``.

Gaussian sum
------------
``N`` hypotheses ``psi_i = 2 pi i / N`` with sigma ``2 pi / N / 2`` and equal weights; at
every GNSS epoch each EKF updates and its weight is multiplied by the likelihood of its
innovation, ``w_i <- w_i N(nu_i; 0, S_i)`` (normalised; components below ``prune`` of the
largest are dropped). Mixture yaw: circular weighted mean ``psi_bar``; spread
``sigma^2 = sum w_i (P_psi,i + wrap(psi_i - psi_bar)^2)``. **Hand-over** at the first epoch
with ``sigma < handover_sigma`` (and at least ``min_epochs`` updates): the result holds the
dominant component's state, its 8x8 covariance, ``C_nb = R3(psi) C_mb`` at that time, and
``yaw0`` the heading at the search start (``C_nb(t0) = R3(psi + b_gz (t_h - t0)) C_mb(t0)``),
so an error-state filter can start from there. The vertical velocity is not estimated.

Observability: the yaw is seen only through the horizontal specific force (speed changes,
turns); on a straight line at constant speed the hypotheses stay equal (the result says
so: no hand-over). No non-holonomic assumption is made (valid for a hand-held device).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from ..attitude import dcm_nb_from_euler
from ..io.errors import InputError
from .alignment import _rod

__all__ = ["HeadingSearchConfig", "HeadingSearchResult", "yaw_free_sums", "search_heading", "wrap"]


def wrap(a):
    """Angle(s) wrapped to [-pi, pi)."""
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


@dataclass(frozen=True)
class HeadingSearchConfig:
    """Settings (SI). ``n_hyp`` hypotheses; ``vel_sigma`` m/s per GNSS velocity component
    (used when the caller gives none); ``gyro_bias_sigma`` rad/s (vertical gyro error,
    initial); ``accel_sigma`` m/s^2 (body-fixed horizontal accelerometer error, initial);
    ``level_sigma`` m/s^2 (level-frame error: ``g`` times the levelling error); ``arw``
    rad/sqrt(s), ``vrw`` m/s/sqrt(s); ``q_gyro`` rad^2/s^3 and ``q_accel`` (m/s^2)^2/s
    random-walk densities; ``gyro_bias_h_sigma`` rad/s horizontal gyro bias (None: as
    ``gyro_bias_sigma``) and ``tilt_tau`` s for the level-frame error's process noise;
    ``gyro_sf_sigma``, ``gyro_mis_sigma`` (rad) gyro scale factor and misalignment;
    ``handover_sigma`` rad; ``min_epochs``; ``prune`` relative
    weight; ``max_step`` s of IMU data per propagation step (splits long GNSS gaps)."""

    n_hyp: int = 24
    vel_sigma: float = 0.1
    gyro_bias_sigma: float = 0.01
    accel_sigma: float = 0.1
    level_sigma: float = 0.1
    arw: float = 0.005
    vrw: float = 0.005
    q_gyro: float = 1e-8
    q_accel: float = 1e-5
    gyro_bias_h_sigma: float | None = None
    tilt_tau: float = 10.0
    gyro_sf_sigma: float = 1e-3
    gyro_mis_sigma: float = 1e-3
    handover_sigma: float = 3.0 * math.pi / 180
    min_epochs: int = 3
    prune: float = 1e-9
    max_step: float = 1.0


@dataclass(frozen=True, eq=False)
class HeadingSearchResult:
    """``converged``: hand-over reached; ``k_handover`` GNSS epoch index (into the given
    epochs) and ``i_handover`` IMU sample index (end of sample) of the hand-over;
    ``t_handover`` s (the caller's clock); ``yaw`` rad at hand-over, ``sigma_yaw`` (mixture);
    ``yaw0`` heading at the search start; ``C_nb`` (3,3) at hand-over; ``C_nb0`` at the
    start; ``x`` (8,) and ``P`` (8,8) of the dominant component; ``history``: per GNSS
    epoch ``t``, ``yaw`` (mixture mean of psi mapped to the body heading), ``sigma``,
    ``n_alive``, ``w_max``; and ``hyp_yaw`` (rad), ``hyp_w`` the surviving hypotheses'
    body headings and normalized weights at the hand-over (or the last epoch)."""

    converged: bool
    k_handover: int
    i_handover: int
    t_handover: float
    yaw: float
    sigma_yaw: float
    yaw0: float
    C_nb: np.ndarray
    C_nb0: np.ndarray
    x: np.ndarray
    P: np.ndarray
    history: dict = field(default_factory=dict)


@njit(cache=True)
def _yaw_free_kernel(C0, dth, dv, dts, C_out, cdv, cdt):
    """Per sample: C_mb at the end (N,3,3), [C_mb dv'] (N,3) (attitude at the sample's middle,
    to first order), [C_mb] dt (N,3,3) likewise."""
    C = C0.copy()
    A = np.empty((3, 3))
    T = np.empty((3, 3))
    px = py = pz = 0.0
    qx = qy = qz = 0.0
    for k in range(dth.shape[0]):
        tx, ty, tz = dth[k, 0], dth[k, 1], dth[k, 2]
        ux, uy, uz = dv[k, 0], dv[k, 1], dv[k, 2]
        cx = tx + (py * tz - pz * ty) / 12.0
        cy = ty + (pz * tx - px * tz) / 12.0
        cz = tz + (px * ty - py * tx) / 12.0
        sx = ux + 0.5 * (ty * uz - tz * uy) + ((py * uz - pz * uy) + (qy * tz - qz * ty)) / 12.0
        sy = uy + 0.5 * (tz * ux - tx * uz) + ((pz * ux - px * uz) + (qz * tx - qx * tz)) / 12.0
        sz = uz + 0.5 * (tx * uy - ty * ux) + ((px * uy - py * ux) + (qx * ty - qy * tx)) / 12.0
        px, py, pz, qx, qy, qz = tx, ty, tz, ux, uy, uz
        for i in range(3):
            cdv[k, i] = C[i, 0] * sx + C[i, 1] * sy + C[i, 2] * sz
        _rod(cx, cy, cz, A)             # Rodrigues exp([c x]) (the alignment kernel's)
        for i in range(3):
            for j in range(3):
                T[i, j] = C[i, 0] * A[0, j] + C[i, 1] * A[1, j] + C[i, 2] * A[2, j]
        for i in range(3):
            for j in range(3):
                cdt[k, i, j] = 0.5 * (C[i, j] + T[i, j]) * dts[k]
                C[i, j] = T[i, j]
                C_out[k, i, j] = T[i, j]


def yaw_free_sums(C_mb0, dtheta_b, dv_b, dt):
    """Yaw-free strapdown (module doc): ``(C_mb (N,3,3) at each sample end, C_mb dv' (N,3),
    C_mb dt (N,3,3))``; inputs (N,3) rad, m/s and (N,) s."""
    n = len(dtheta_b)
    C_out = np.empty((n, 3, 3))
    cdv = np.empty((n, 3))
    cdt = np.empty((n, 3, 3))
    # dt as a fresh writable (n,) array whatever was given (scalar or array): one numba
    # specialization, the one `deepnav warmup` compiles
    _yaw_free_kernel(np.ascontiguousarray(C_mb0, dtype=float), np.ascontiguousarray(dtheta_b, float),
                     np.ascontiguousarray(dv_b, float),
                     np.array(np.broadcast_to(np.asarray(dt, float), (n,)), dtype=float), C_out, cdv, cdt)
    return C_out, cdv, cdt


def _R(psi):
    c, s = np.cos(psi), np.sin(psi)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)       # (N,2,2)


def _dR(psi):
    c, s = np.cos(psi), np.sin(psi)
    return np.stack([np.stack([-s, -c], -1), np.stack([c, -s], -1)], -2)


def _rot3(psi):
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _mixture(w, psi, Ppsi):
    m = math.atan2(float(np.sum(w * np.sin(psi))), float(np.sum(w * np.cos(psi))))
    d = wrap(psi - m)
    return m, math.sqrt(float(np.sum(w * (Ppsi + d * d))))


def search_heading(dtheta_b, dv_b, dt, i_epoch, v_ne, *, roll0: float = 0.0, pitch0: float = 0.0,
                   v_sigma=None, t=None, config: HeadingSearchConfig = HeadingSearchConfig(),
                   stop_at_handover: bool = True) -> HeadingSearchResult:
    """Unknown-heading search (module doc) over IMU samples ``0..`` (increments ``dtheta_b``,
    ``dv_b`` (N,3) rad, m/s in body axes, ``dt`` (N,) s) from a level attitude
    ``roll0``, ``pitch0`` (rad) at the start of sample 0.

    ``i_epoch`` (K,) int: the IMU sample index at whose end each GNSS velocity applies
    (strictly increasing, >= 0); ``v_ne`` (K,2) m/s north/east; ``v_sigma`` (K,) m/s per
    component (default ``config.vel_sigma``); ``t`` (N,) sample end times for the history
    (default cumulated dt). The search starts at the first epoch (velocity = its GNSS
    velocity). ``stop_at_handover=False`` runs every epoch (history of the whole span).
    """
    cfg = config
    dth = np.asarray(dtheta_b, float)
    dvv = np.asarray(dv_b, float)
    n = len(dth)
    dts = np.broadcast_to(np.asarray(dt, float), (n,))
    ie = np.asarray(i_epoch, dtype=np.int64)
    z = np.asarray(v_ne, float)
    K = len(ie)
    if dth.shape != (n, 3) or dvv.shape != (n, 3) or z.shape != (K, 2):
        raise InputError("<heading search>", None, "inputs", f"shapes dtheta {dth.shape}, dv {dvv.shape}, "
                         f"v_ne {z.shape}; expected (N,3), (N,3), (K,2)")
    if K < 2 or np.any(np.diff(ie) <= 0) or ie[0] < 0 or ie[-1] >= n:
        raise InputError("<heading search>", None, "i_epoch",
                         "need >= 2 strictly increasing sample indices inside the IMU span")
    if not (np.all(np.isfinite(z)) and np.all(np.isfinite(dth)) and np.all(np.isfinite(dvv))):
        raise InputError("<heading search>", None, "inputs", "non-finite value")
    sig = np.full(K, cfg.vel_sigma) if v_sigma is None else np.broadcast_to(np.asarray(v_sigma, float), (K,))
    if not np.all(sig > 0):
        raise InputError("<heading search>", None, "v_sigma", "must be > 0")
    tt = np.cumsum(dts) if t is None else np.asarray(t, float)

    C_m0 = dcm_nb_from_euler(roll0, pitch0, 0.0)
    Cm, cdv, cdt = yaw_free_sums(C_m0, dth, dvv, dts)
    yaw_m = np.arctan2(Cm[:, 1, 0], Cm[:, 0, 0])      # heading of C_mb: body yaw = psi + yaw_m
    i0 = int(ie[0])                              # search starts at the end of sample i0
    cum_du = np.concatenate([np.zeros((1, 3)), np.cumsum(cdv, axis=0)])
    cum_A = np.concatenate([np.zeros((1, 3, 3)), np.cumsum(cdt, axis=0)])
    tend = np.concatenate([[0.0], np.cumsum(dts)])           # tend[k+1] = end of sample k
    cum_tdu = np.concatenate([np.zeros((1, 3)), np.cumsum(tend[1:, None] * cdv, axis=0)])

    N = int(cfg.n_hyp)
    if N < 2:
        raise InputError("<heading search>", None, "n_hyp", f"need >= 2, got {N}")
    nx = 8
    X = np.zeros((N, nx))
    X[:, 0:2] = z[0]
    X[:, 2] = 2 * math.pi * np.arange(N) / N
    P0 = np.diag([sig[0] ** 2, sig[0] ** 2, (math.pi / N) ** 2, cfg.gyro_bias_sigma ** 2,
                  cfg.accel_sigma ** 2, cfg.accel_sigma ** 2, cfg.level_sigma ** 2, cfg.level_sigma ** 2])
    P = np.repeat(P0[None], N, axis=0)
    logw = np.full(N, -math.log(N))
    H = np.zeros((2, nx))
    H[0, 0] = H[1, 1] = 1.0
    hist = {k: [] for k in ("t", "yaw", "sigma", "n_alive", "w_max")}
    hand = None
    max_n = max(1, int(round(cfg.max_step / float(np.median(dts)))))
    rot_v = np.concatenate([[0.0], np.cumsum(np.abs(np.einsum("nj,nj->n", Cm[:, 2, :], dth)))])
    rot_all = np.concatenate([[0.0], np.cumsum(np.linalg.norm(dth, axis=1))])
    s_gh = cfg.gyro_bias_sigma if cfg.gyro_bias_h_sigma is None else cfg.gyro_bias_h_sigma
    q_c = cfg.q_accel + (9.81 * s_gh) ** 2 * cfg.tilt_tau

    def propagate(X, P, a, b):
        """Samples a..b-1 (interval from end of sample a-1 to end of b-1)."""
        T = tend[b] - tend[a]
        du = (cum_du[b] - cum_du[a])[:2]
        A = (cum_A[b] - cum_A[a])[:2, :2]
        B = (cum_tdu[b] - cum_tdu[a])[:2] - tend[a] * du
        psi, bgz, acc, lev = X[:, 2], X[:, 3], X[:, 4:6], X[:, 6:8]
        R, dR = _R(psi), _dR(psi)
        eff = du[None, :] - acc @ A.T                              # (N,2)
        Xn = X.copy()
        Xn[:, 0:2] += np.einsum("nij,nj->ni", R, eff) - bgz[:, None] * (dR @ B) - lev * T
        Xn[:, 2] = psi - bgz * T
        F = np.repeat(np.eye(nx)[None], len(X), axis=0)
        F[:, 0:2, 2] = np.einsum("nij,nj->ni", dR, eff)
        F[:, 0:2, 3] = -dR @ B
        F[:, 0:2, 4:6] = -R @ A
        F[:, 0:2, 6:8] = -T * np.eye(2)
        F[:, 2, 3] = -T
        rot = rot_v[b] - rot_v[a]                   # |rotation| about the vertical, about all axes
        rtot = rot_all[b] - rot_all[a]
        Q = np.diag([cfg.vrw ** 2 * T + cfg.q_accel * T ** 3 / 3] * 2
                    + [cfg.arw ** 2 * T + (cfg.gyro_sf_sigma * rot) ** 2, cfg.q_gyro * T]
                    + [cfg.q_accel * T] * 2 + [q_c * T + (9.81 * cfg.gyro_mis_sigma * rtot) ** 2] * 2)
        Pn = F @ P @ np.swapaxes(F, 1, 2) + Q
        return Xn, Pn

    for k in range(K):
        if k > 0:
            a = int(ie[k - 1]) + 1
            while a < int(ie[k]) + 1:
                b = min(a + max_n, int(ie[k]) + 1)
                X, P = propagate(X, P, a, b)
                a = b
            Rm = np.eye(2) * sig[k] ** 2
            nu = z[k][None, :] - X[:, 0:2]
            S = P[:, 0:2, 0:2] + Rm
            Si = np.linalg.inv(S)
            Kg = P[:, :, 0:2] @ Si
            X = X + np.einsum("nij,nj->ni", Kg, nu)
            IKH = np.eye(nx)[None] - Kg @ H
            P = IKH @ P @ np.swapaxes(IKH, 1, 2) + Kg @ Rm @ np.swapaxes(Kg, 1, 2)
            P = 0.5 * (P + np.swapaxes(P, 1, 2))
            logw = logw - 0.5 * (np.einsum("ni,nij,nj->n", nu, Si, nu) + np.log(np.linalg.det(S)))
            logw -= logw.max()
            keep = logw > math.log(cfg.prune)
            X, P, logw = X[keep], P[keep], logw[keep]
            logw -= math.log(np.sum(np.exp(logw)))
        w = np.exp(logw)
        m, s = _mixture(w, X[:, 2], P[:, 2, 2])
        hist["t"].append(float(tt[ie[k]]))
        hist["yaw"].append(float(wrap(m + yaw_m[ie[k]])))
        hist["sigma"].append(s)
        hist["n_alive"].append(len(X))
        hist["w_max"].append(float(w.max()))
        # the surviving hypotheses (heading of the body axes, weight) at this epoch
        hyp = (np.asarray([wrap(float(x) + yaw_m[ie[k]]) for x in X[:, 2]]), w.copy())
        if hand is None and k >= cfg.min_epochs and s < cfg.handover_sigma:
            j = int(np.argmax(w))
            hand = (k, X[j].copy(), P[j].copy(), m, s)
            if stop_at_handover:
                break
    H_ = {kk: np.asarray(v) for kk, v in hist.items()}
    if len(H_["t"]):
        H_["hyp_yaw"], H_["hyp_w"] = hyp        # at the hand-over (or the last epoch)
    if hand is None:
        j = int(np.argmax(np.exp(logw)))
        k = len(H_["t"]) - 1
        hand_ = (k, X[j].copy(), P[j].copy(), H_["yaw"][-1], H_["sigma"][-1])
        converged = False
    else:
        hand_ = hand
        converged = True
    k, xj, Pj, m, s = hand_
    ih = int(ie[k])
    C_nb = _rot3(float(xj[2])) @ Cm[ih]
    psi0 = float(xj[2] + xj[3] * (tend[ih + 1] - tend[i0 + 1]))
    C_nb0 = _rot3(psi0) @ Cm[i0]
    yaw = math.atan2(C_nb[1, 0], C_nb[0, 0])
    yaw0 = math.atan2(C_nb0[1, 0], C_nb0[0, 0])
    return HeadingSearchResult(converged, k, ih, float(tt[ih]), yaw, s, yaw0, C_nb, C_nb0, xj, Pj, H_)
