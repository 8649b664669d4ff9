"""Recording closed-loop forward pass and Rauch-Tung-Striebel smoother (post-processing).

Forward pass (:func:`run_recording_filter`)
-------------------------------------------
The closed-loop error-state EKF of :mod:`deepnav.estimation.engine` itself — the
engine's loop (:class:`~deepnav.estimation.engine.FilterSession` with ``record=True``,
one compiled kernel for both), frame ``l`` or ``e``, with the IMU-to-antenna lever arm,
the per-sample intervals ``dt`` of an irregular log, and a record, at every measurement
epoch ``j = 0..K-1``, of

* ``Pm[j] = P_j^-`` prior covariance, ``Pp[j] = P_j^+`` posterior covariance;
* ``Phi[j]``: transition of the error state from the previous epoch's posterior
  (epoch ``j-1`` after its reset; the start for ``j = 0``) to epoch ``j``'s prior: the
  product of the ``I + F Tc`` factors the covariance propagation used, so that
  ``P_j^- = Phi_j P_{j-1}^+ Phi_j^T + Q_j`` holds exactly (``Q_j`` accumulated noise);
* ``dx[j]``: the posterior error-state estimate (the correction fed back at the reset);
* the corrected nominal at epoch ``j`` (after the reset): ``q, v, r, clk, p``.

Lever arm (``lever_b``, body axes, m, from the IMU centre to the antenna phase centre)::

    r_a = r + C_nb l_b,        v_a = v + C_nb (w_nb_b x l_b)
    (frame e: w_nb_b = w_ib_b - C_nb^T w_ie_e; frame l: w_nb_b = w_ib_b)

The pseudorange and rate are predicted at the antenna (``r_a``, ``v_a``). With
``C_hat = (I - [phi x]) C``: ``r_a_hat - r_a = dr + a x phi`` (``a = C_nb l_b``), so the
pseudorange row gains ``d(rho) = ... + (u x a) . phi`` and the rate row
``(hr x a) . phi``. Neglected (documented approximation): the attitude and gyro-drift
sensitivity of the lever-arm *velocity* ``C (w x l)`` (|w| |l| phi: below 1 mm/s for a
1 m arm at 0.5 rad/s and 2 mrad), and the rate ``w`` is the mean compensated rate of
the last covariance interval. Loose coupling: position rows ``-(dr + [a x] phi)``,
velocity rows ``-dv``.

Closed-loop RTS recursion
-------------------------
Error state relative to a nominal, ``e = nominal (-) truth`` (layout signs: ``dr =
r_hat - r``, ``C_hat = (I - [phi x]) C``, instrument and clock residual ``true -
estimated``). At epoch ``j`` the filter computes ``dx_j = E[e_j^- | z_0..j]`` (error of
the nominal *before* the reset, prior mean 0) and feeds it back, so the error of the
corrected nominal is ``e_j^+ = e_j^- - dx_j`` with mean 0 and covariance ``P_j^+``.
Between epochs ``e_{j+1}^- = Phi_{j+1} e_j^+ + w`` (linearized about the corrected
nominal). The smoother estimates ``d_j = E[e_j^+ | z_0..K-1]`` (the smoothed error
of the corrected nominal)::

    d_{K-1} = 0,                         Ps_{K-1} = P_{K-1}^+
    A_j     = P_j^+ Phi_{j+1}^T (P_{j+1}^-)^-1
    d_j     = A_j (d_{j+1} + dx_{j+1})   # E[e_{j+1}^- | all] = d_{j+1} + dx_{j+1}, prior mean 0
    Ps_j    = P_j^+ + A_j (Ps_{j+1} - P_{j+1}^-) A_j^T

(``dx_{j+1}`` is a function of the data, so conditioning on all data shifts the mean and
leaves the covariance: ``Cov[e_{j+1}^- | all] = Ps_{j+1}``.) The smoothed state at
epoch ``j`` is the corrected nominal corrected once more by ``d_j``::

    r_s = r_j - d_r,   v_s = v_j - d_v,   C_s = exp([d_phi x]) C_j,
    p_s = p_j + d_eps, clk_s = clk_j + d_clk,        sigma_s = sqrt(diag Ps_j)

Epochs where no scalar was accepted have ``dx = 0``, ``P^+ = P^-``; the recursion is
unchanged. ``A_j`` is computed with a linear solve against ``P_{j+1}^-`` (symmetrized).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..attitude import quat_to_dcm, rotvec_to_dcm
from ..frames import LaunchFrame
from ..imu.grades import ImuSpec
from ..imu.model import PARAM_NAMES
from .engine import FilterConfig, FilterSession, GnssEpochs, LooseEpochs, NavInit
from .layout import StateLayout

__all__ = ["RecordedPass", "SmoothedResult", "run_recording_filter", "rts_smooth"]


@dataclass(frozen=True, kw_only=True)
class RecordedPass:
    """Forward pass with its record (module doc). Output-rate arrays (J rows at the
    covariance rate, ``out_idx`` IMU sample index, ``t = out_idx T``): ``C_nb (J,3,3)``,
    ``v, r (J,3)``, ``clk (J,2)``, ``params (J,27)``, ``sigma (J,n)``. Epoch arrays (K rows,
    ``meas_idx``): ``Pm, Pp, Phi (K,n,n)``, ``dx (K,n)``, ``ep_C (K,3,3)``, ``ep_v, ep_r (K,3)``,
    ``ep_clk (K,2)``, ``ep_params (K,27)`` (corrected nominal), innovations as in
    :class:`deepnav.estimation.engine.FilterResult`."""

    layout: StateLayout
    frame: str
    T: float
    out_idx: np.ndarray
    t: np.ndarray
    C_nb: np.ndarray
    v: np.ndarray
    r: np.ndarray
    clk: np.ndarray
    params: np.ndarray
    sigma: np.ndarray
    meas_idx: np.ndarray
    innov: np.ndarray
    innov_var: np.ndarray
    accepted: np.ndarray
    nis: np.ndarray
    nmeas: np.ndarray
    Pm: np.ndarray
    Pp: np.ndarray
    Phi: np.ndarray
    dx: np.ndarray
    ep_C: np.ndarray
    ep_v: np.ndarray
    ep_r: np.ndarray
    ep_clk: np.ndarray
    ep_params: np.ndarray
    P_final: np.ndarray
    lever_b: np.ndarray
    t_samples: np.ndarray | None = None   # (N+1,) s, end time of each IMU sample from the start
    ep_isb: np.ndarray | None = None      # (K,5) m inter-system biases (G E C R J) at the epochs
    isb: np.ndarray | None = None         # (J,5) m at the output rate
    cons_kind: np.ndarray | None = None   # (K,) constraints applied per epoch (see FilterResult)
    cons_res: np.ndarray | None = None
    cons_var: np.ndarray | None = None
    cons_acc: np.ndarray | None = None

    closed_loop = True

    @property
    def t_meas(self) -> np.ndarray:
        """(K,) s since the start: time of each measurement epoch (actual sample times)."""
        if self.t_samples is None:
            return self.meas_idx * self.T
        return self.t_samples[self.meas_idx]

    @property
    def x(self):
        return np.zeros_like(self.sigma)

    def param(self, name: str) -> np.ndarray:
        return self.params[:, PARAM_NAMES.index(name)]

    @property
    def ep_sigma(self) -> np.ndarray:
        """(K,n) forward posterior 1-sigma at the epochs."""
        return np.sqrt(np.maximum(np.diagonal(self.Pp, axis1=1, axis2=2), 0.0))


@dataclass(frozen=True, kw_only=True)
class SmoothedResult:
    """Smoothed solution at the K measurement epochs (``idx`` IMU sample index,
    ``t = idx T`` s): ``C_nb (K,3,3)``, ``v, r (K,3)`` (nav frame), ``clk (K,2)`` (m, m/s),
    ``params (K,27)`` (estimated instrument errors, SI; only the layout's are changed
    by the smoother), ``d (K,n)`` smoothed error of the forward corrected nominal,
    ``P (K,n,n)`` smoothed covariance, ``sigma (K,n)``."""

    layout: StateLayout
    frame: str
    idx: np.ndarray
    t: np.ndarray
    C_nb: np.ndarray
    v: np.ndarray
    r: np.ndarray
    clk: np.ndarray
    params: np.ndarray
    d: np.ndarray
    P: np.ndarray
    sigma: np.ndarray
    isb: np.ndarray | None = None    # (K,5) m smoothed inter-system biases (G E C R J)

    closed_loop = True

    @property
    def x(self):
        return np.zeros_like(self.sigma)

    @property
    def out_idx(self):
        return self.idx

    def param(self, name: str) -> np.ndarray:
        return self.params[:, PARAM_NAMES.index(name)]


def run_recording_filter(frame: LaunchFrame | None, dtheta_m, dv_m, T: float, init: NavInit,
                         cfg: FilterConfig, spec: ImuSpec | None, meas: GnssEpochs | LooseEpochs,
                         P0: np.ndarray | None = None, lever_b=(0.0, 0.0, 0.0), *, dt=None,
                         constraints=None) -> RecordedPass:
    """Closed-loop forward pass over N raw increments ``(N,3)`` (rad, m/s) of nominal
    interval ``T`` s, recording what the smoother needs (module doc): the engine's own
    loop (:class:`deepnav.estimation.engine.FilterSession` with ``record=True``).
    Arguments as :func:`deepnav.estimation.engine.run_filter`; ``lever_b`` (3,) m body
    axes; ``dt`` (N,) s the actual interval of each sample (None: all ``T``);
    ``constraints`` (ZUPT/ZARU/NHC epochs, :mod:`deepnav.estimation.constraints`): their
    epochs join the record (the epoch list is the union with ``meas``)."""
    if not cfg.closed_loop:
        raise ValueError("run_recording_filter: closed loop only (FilterConfig.closed_loop=True)")
    if frame is None and cfg.frame == "l":
        raise ValueError("run_recording_filter: the launch frame is needed for frame 'l'")
    ses = FilterSession(frame, dtheta_m, dv_m, T, init, cfg, spec, P0, None, dt=dt, lever_b=lever_b,
                        record=True)
    if meas.idx.size and (np.any(np.diff(meas.idx) <= 0) or meas.idx[0] < 1 or meas.idx[-1] > ses.N):
        raise ValueError("measurement epochs: IMU sample indices must be strictly increasing in [1, N]")
    ses.advance(ses.N, meas, constraints)
    res = ses.result()
    b = ses._batches[0]
    Pm, Pp, Phi, dx, q, v, r, clk, p, isb = b[10:20]
    return RecordedPass(layout=res.layout, frame=res.frame, T=float(T), out_idx=res.out_idx, t=res.t, C_nb=res.C_nb,
                        v=res.v, r=res.r, clk=res.clk, params=res.params, sigma=res.sigma, meas_idx=res.meas_idx,
                        innov=res.innov, innov_var=res.innov_var, accepted=res.accepted, nis=res.nis,
                        nmeas=res.nmeas, Pm=Pm, Pp=Pp, Phi=Phi, dx=dx, ep_C=quat_to_dcm(q), ep_v=v, ep_r=r,
                        ep_clk=clk, ep_params=p, P_final=res.P_final, lever_b=ses.lever_b, t_samples=ses.t_samples,
                        ep_isb=isb, isb=res.isb, cons_kind=res.cons_kind, cons_res=res.cons_res,
                        cons_var=res.cons_var, cons_acc=res.cons_acc)


def _solve_spd(S, B):
    """S^-1 B for a symmetric positive definite S (LU solve of the symmetrized matrix;
    lstsq fallback if singular). numpy's solve, not scipy's Cholesky: on small
    matrices the latter was 300x slower here (LAPACK threading)."""
    S = 0.5 * (S + S.T)
    try:
        return np.linalg.solve(S, B)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(S, B, rcond=None)[0]


def rts_smooth(rec: RecordedPass) -> SmoothedResult:
    """Closed-loop RTS smoother over a :class:`RecordedPass` (equations in the module doc)."""
    L = rec.layout
    K, n = rec.dx.shape
    if K == 0:
        raise ValueError("rts_smooth: the forward pass has no measurement epoch")
    d = np.zeros((K, n))
    Ps = np.empty((K, n, n))
    Ps[-1] = rec.Pp[-1]
    for j in range(K - 2, -1, -1):
        Pm1 = rec.Pm[j + 1]
        # A = Pp Phi^T Pm^-1  ->  A^T = Pm^-1 Phi Pp
        A = _solve_spd(Pm1, rec.Phi[j + 1] @ rec.Pp[j]).T
        d[j] = A @ (d[j + 1] + rec.dx[j + 1])
        P = rec.Pp[j] + A @ (Ps[j + 1] - Pm1) @ A.T
        Ps[j] = 0.5 * (P + P.T)
    r = rec.ep_r - d[:, L.pos]
    v = rec.ep_v - d[:, L.vel]
    C = rotvec_to_dcm(d[:, L.att]) @ rec.ep_C
    params = rec.ep_params.copy()
    for k, s in enumerate(L.param_index):
        if s >= 0:
            params[:, k] += d[:, s]
    clk = rec.ep_clk.copy()
    if "clock" in L:
        clk = clk + d[:, L.clock]
    isb = None if rec.ep_isb is None else rec.ep_isb.copy()
    if isb is not None:
        for k, s in enumerate(L.isb_index):
            if s >= 0:
                isb[:, k] += d[:, s]
    sig = np.sqrt(np.maximum(np.diagonal(Ps, axis1=1, axis2=2), 0.0))
    return SmoothedResult(layout=L, frame=rec.frame, idx=rec.meas_idx.copy(), t=rec.t_meas, C_nb=C, v=v, r=r,
                          clk=clk, params=params, d=d, P=Ps, sigma=sig, isb=isb)
