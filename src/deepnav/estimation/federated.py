"""Carlson's federated filter over the closed-loop error-state engine.

Architecture (N. A. Carlson, "Federated square root filter for decentralized parallel
processes", IEEE Trans. AES 26(3), 1990; the "fusion-reset" mode)::

    local filter g = 1..G:  a full FilterSession (38 states) on its own INS copy, fed
                            only the measurements of its channel group; time update
                            with Q / beta_g  (information sharing, sum beta_g = 1)
    master:                 a FilterSession fed no measurements (the reference
                            propagation, holding the fused solution between fusions)
    every `fusion_every` measurement epochs (at the epoch's IMU sample k):
        dx_g  = nav_ref (-) nav_g                 (the local's accumulated correction)
        P_f   = ( sum_g P_g^-1 )^-1,   dx_f = P_f sum_g P_g^-1 dx_g
        master: nav <- nav_ref (+) dx_f,  P <- P_f
        reset (if `reset`): every local  nav_g <- master nav,  P_g <- P_f / beta_g

Error-state difference ``(-)`` and its inverse ``(+)`` are those of the engine's closed
loop feedback (``_kernels.apply_feedback``: ``r -= dr``, ``v -= dv``,
``C_nb <- exp([phi x]) C_nb``, ``p += eps``, ``clock += d``)::

    dr = r_ref - r_g,  dv = v_ref - v_g,  phi = rotvec(q_g * q_ref^*),
    eps = p_g - p_ref,  dclk = clk_g - clk_ref

so that ``nav_ref (+) (nav_ref (-) nav_g) = nav_g`` to round-off (tested). Inverses are
taken in the coordinates scaled by ``D = sqrt(diag(P_ref))`` (the 38 variances span ~20
orders of magnitude).

Why this is exact at ``fusion_every = 1`` with reset: all locals start the epoch from the
master's nominal and ``P_m / beta_g``; the covariance propagation
``P + Tc (F P + P F^T) + Tc^2 F P F^T + Q Tc`` is linear in ``(P, Q)``, so each local
holds ``P^- / beta_g``; each local update from a zero prior gives
``P_g^-1 = beta_g P^-^-1 + H_g^T R_g^-1 H_g`` and ``P_g^-1 dx_g = H_g^T R_g^-1 nu_g`` with
the same linearisation point; the sums are the centralized information update. With
fusion every ``n > 1`` epochs the locals run on their own between fusions (each sees only
its satellites and the shared prior) and the fused result is suboptimal, the price of the
architecture's fault isolation and parallelism. With ``reset=False`` the locals never
take the fused solution back ("no-reset" mode: the master is an output only).

Chi-square gating is per local (each local's own innovation variance). The master's
recorded solution between fusions is its unaided propagation from the last fusion, the
honest "master solution"; at each fusion epoch the fused values overwrite the output
row of that IMU sample. Innovations, NIS and accepted flags of the result are the
locals' (each channel belongs to one group).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ..attitude import quat_conj, quat_mult, quat_to_rotvec
from . import _kernels as K
from . import _slots as S
from .engine import FilterConfig, FilterResult, FilterSession, GnssEpochs, NavInit

__all__ = ["FederatedSession", "nav_difference", "apply_difference", "fuse_information"]


def nav_difference(L, nav_ref: np.ndarray, nav_g: np.ndarray) -> np.ndarray:
    """Error-state vector dx (L.n,) with ``nav_g = nav_ref (+) dx`` (module doc)."""
    dx = np.zeros(L.n)
    dx[L.pos] = nav_ref[S.R_LO:S.R_HI] - nav_g[S.R_LO:S.R_HI]
    dx[L.vel] = nav_ref[S.V_LO:S.V_HI] - nav_g[S.V_LO:S.V_HI]
    dx[L.att] = quat_to_rotvec(quat_mult(nav_g[S.Q_LO:S.Q_HI], quat_conj(nav_ref[S.Q_LO:S.Q_HI])))
    for k, s in enumerate(L.param_index):
        if s >= 0:
            dx[s] = nav_g[S.P_LO + k] - nav_ref[S.P_LO + k]
    if "clock" in L:
        dx[L.clock] = nav_g[S.CLK_LO:S.CLK_HI] - nav_ref[S.CLK_LO:S.CLK_HI]
    return dx


def apply_difference(L, nav: np.ndarray, dx: np.ndarray) -> None:
    """``nav <- nav (+) dx`` in place (the engine's feedback kernel)."""
    x = np.array(dx, dtype=float)
    iclk = L.start("clock") if "clock" in L else -1
    K.apply_feedback(nav[S.Q_LO:S.Q_HI], nav[S.V_LO:S.V_HI], nav[S.R_LO:S.R_HI], nav[S.CLK_LO:S.CLK_HI],
                     nav[S.P_LO:S.P_HI], x, L.param_index,
                     L.start("pos"), L.start("vel"), L.start("att"), iclk)


def fuse_information(dxs, Ps, scale):
    """``P_f = (sum P_g^-1)^-1``, ``dx_f = P_f sum P_g^-1 dx_g`` computed in the coordinates
    ``y = x / scale`` (Cholesky of each scaled local covariance). Returns (dx_f, P_f)."""
    s = np.asarray(scale, float)
    n = s.size
    info = np.zeros((n, n))
    iv = np.zeros(n)
    for dx, P in zip(dxs, Ps):
        Ps_ = P / np.outer(s, s)
        Ps_ = 0.5 * (Ps_ + Ps_.T)
        c = np.linalg.cholesky(Ps_)
        ci = np.linalg.solve(c, np.eye(n))          # c^-1
        Y = ci.T @ ci
        info += Y
        iv += Y @ (dx / s)
    c = np.linalg.cholesky(0.5 * (info + info.T))
    ci = np.linalg.solve(c, np.eye(n))
    Pf_s = ci.T @ ci
    dxf = s * (Pf_s @ iv)
    Pf = Pf_s * np.outer(s, s)
    return dxf, 0.5 * (Pf + Pf.T)


class FederatedSession:
    """Federated counterpart of :class:`~deepnav.estimation.engine.FilterSession`
    (module doc). ``groups``: a sequence of G arrays, each the measurement columns
    (channels / satellites of a ``GnssEpochs``) that local g processes; a column in no
    group is ignored. ``beta``: G information-sharing factors (> 0, sum 1; default
    equal). ``fusion_every``: measurement epochs between fusions."""

    def __init__(self, frame, dtheta_m, dv_m, T: float, init: NavInit, cfg: FilterConfig, spec,
                 groups, beta=None, fusion_every: int = 1, reset: bool = True,
                 P0: np.ndarray | None = None, p_rate_hz: float = 1.0):
        if not cfg.closed_loop:
            raise ValueError("FederatedSession: the federated filter runs in closed loop only")
        if "clone" in cfg.layout:
            raise ValueError("FederatedSession: the state block 'clone' (TDCP) is not implemented in the "
                             "federated filter")
        self.groups = [np.asarray(g, dtype=np.int64).ravel() for g in groups]
        G = len(self.groups)
        if G < 1:
            raise ValueError("FederatedSession: need at least one group")
        flat = np.concatenate(self.groups) if G else np.zeros(0, np.int64)
        if flat.size != np.unique(flat).size:
            raise ValueError("FederatedSession: a measurement column belongs to two groups")
        self.beta = np.full(G, 1.0 / G) if beta is None else np.asarray(beta, float)
        if self.beta.shape != (G,) or np.any(self.beta <= 0) or abs(self.beta.sum() - 1.0) > 1e-9:
            raise ValueError("FederatedSession: beta must be G factors > 0 summing to 1")
        if int(fusion_every) < 1:
            raise ValueError("FederatedSession: fusion_every must be >= 1")
        self.fusion_every, self.reset = int(fusion_every), bool(reset)
        self.cfg, self.L = cfg, cfg.layout
        self.master = FilterSession(frame, dtheta_m, dv_m, T, init, cfg, spec, P0, p_rate_hz)
        self.locals = []
        for b in self.beta:
            s = FilterSession(frame, dtheta_m, dv_m, T, init, cfg, spec, self.master.P / b, p_rate_hz=1e-6)
            s.qpsd = self.master.qpsd / b
            s.q2 = self.master.q2 / b
            self.locals.append(s)
        self.n_epochs = 0
        self.n_fusions = 0
        self._batches = []

    # state of the master (the fused solution), as FilterSession
    @property
    def k(self):
        return self.master.k

    @property
    def N(self):
        return self.master.N

    @property
    def nav_s(self):
        return self.master.nav_s

    @property
    def clock(self):
        return self.master.clock

    @property
    def P(self):
        return self.master.P

    def local_nav(self, g: int) -> np.ndarray:
        """Current nominal state vector (nav_s) of local filter g."""
        return self.locals[g].nav_s

    def _fuse(self):
        m, L = self.master, self.L
        dxs = [nav_difference(L, m.nav_s, s.nav_s) for s in self.locals]
        scale = np.sqrt(np.maximum(np.diag(m.P), 1e-300))
        dxf, Pf = fuse_information(dxs, [s.P for s in self.locals], scale)
        apply_difference(L, m.nav_s, dxf)
        m.P[:] = Pf
        self.n_fusions += 1
        # the output row of this sample (written by the master's advance) gets the fused values
        jo = int(m.cnt_s[S.C_OUT]) - 1
        if jo >= 0 and m.out_idx[jo] == m.k:
            m.out_q[jo] = m.nav_s[S.Q_LO:S.Q_HI]
            m.out_v[jo] = m.nav_s[S.V_LO:S.V_HI]
            m.out_r[jo] = m.nav_s[S.R_LO:S.R_HI]
            m.out_clk[jo] = m.nav_s[S.CLK_LO:S.CLK_HI]
            m.out_p[jo] = m.nav_s[S.P_LO:S.P_HI]
            m.out_sig[jo] = np.sqrt(np.maximum(np.diag(Pf), 0.0))
        jp = int(m.cnt_s[S.C_POUT]) - 1
        if jp >= 0 and m.pout_idx[jp] == m.k:
            m.out_P[jp] = Pf
        if self.reset:
            for s, b in zip(self.locals, self.beta):
                s.nav_s[:] = m.nav_s
                s.P[:] = Pf / b

    def _mask(self, meas: GnssEpochs, g: int) -> GnssEpochs:
        M = meas.ok.shape[1]
        sel = np.zeros(M, bool)
        cols = self.groups[g]
        sel[cols[cols < M]] = True
        return dataclasses.replace(meas, ok=meas.ok & sel[None, :])

    def advance(self, k_end: int, meas: GnssEpochs | None = None):
        """Process IMU samples up to ``k_end`` and the epochs of ``meas`` in that span
        (each epoch: locals updated, master propagated, fusion when due)."""
        k_end = int(k_end)
        if meas is not None and not isinstance(meas, GnssEpochs):
            raise TypeError("FederatedSession.advance: tight measurements (GnssEpochs) only")
        if not (self.k < k_end <= self.N):
            raise ValueError(f"advance: k_end must be in ({self.k}, {self.N}], got {k_end}")
        if meas is not None and meas.idx.size:
            idx = np.asarray(meas.idx)
            if np.any(np.diff(idx) <= 0) or idx[0] <= max(self.k, 0) or idx[-1] > k_end:
                raise ValueError("measurement epochs: IMU sample indices must be strictly increasing in "
                                 f"[{max(self.k, 0) + 1}, {k_end}]")
            for e in range(idx.size):
                one = GnssEpochs(idx=idx[e:e + 1], sat_pos=meas.sat_pos[e:e + 1], sat_vel=meas.sat_vel[e:e + 1],
                                 pr=meas.pr[e:e + 1], prr=meas.prr[e:e + 1], pr_sigma=meas.pr_sigma[e:e + 1],
                                 prr_sigma=meas.prr_sigma[e:e + 1], ok=meas.ok[e:e + 1], sats=meas.sats)
                outs = [s.advance(int(idx[e]), self._mask(one, g)) for g, s in enumerate(self.locals)]
                self.master.advance(int(idx[e]))
                innov = np.full_like(outs[0][0], np.nan)
                innov_s = np.full_like(outs[0][1], np.nan)
                acc = np.zeros_like(outs[0][2])
                for g, o in enumerate(outs):
                    cols = self.groups[g]
                    cols = cols[cols < innov.shape[1]]
                    innov[:, cols] = o[0][:, cols]
                    innov_s[:, cols] = o[1][:, cols]
                    acc[:, cols] = o[2][:, cols]
                nis = sum(o[3] for o in outs)
                nmeas = sum(o[4] for o in outs)
                self._batches.append((idx[e:e + 1].astype(np.int64), innov, innov_s, acc, nis, nmeas))
                self.n_epochs += 1
                if self.n_epochs % self.fusion_every == 0:
                    self._fuse()
        if self.k < k_end:
            for s in self.locals:
                s.advance(k_end)
            self.master.advance(k_end)

    def result(self) -> FilterResult:
        """The master's solution (fused at each fusion epoch, propagated between), with
        the locals' innovations."""
        self.master._batches = self._batches
        return self.master.result()
