"""The closed deep-coupling loop (:func:`run_deep`): prediction from the filter, aiding,
the compiled channel bank, lock bookkeeping, measurements into the filter (steps 1-4 of
:mod:`deepnav.deep`). Frames, units, signs and the lock verdict: the package doc."""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from ..constants import C_LIGHT
from ..estimation._slots import CLK_HI, CLK_LO
from ..estimation.engine import FilterSession, GnssEpochs
from ..estimation.federated import FederatedSession
from ..tracking import _kernels as kn
from ..tracking.channel import init_state, pack_params
from ..tracking.correlator import jammed_cn0_dbhz
from ..tracking.loopfilters import natural_frequency
from ..tracking.vector import FastBank
from .adr import adr_rate_hz, adr_rate_sigma_m_s, mid_phase_cyc
from .config import NO_SIGNAL_DBHZ, DeepConfig, loop_config
from .simulation import DeepSim, InertialSatCache, _lagrange_weights, resample_table

__all__ = ["DeepResult", "run_deep"]

# peak phase error of a Kaplan loop (Table 5.6 coefficients) for a frequency step dw, in
# units of dw / w0: order 1 e(t) = (dw/w0)(1 - exp(-w0 t)) -> 1; order 2 and 3 the peak of
# the impulse response of 1/(x^2 + 1.414 x + 1) and x/(x^3 + 2.4 x^2 + 1.1 x + 1)
# (normalised time w0 t), tested in tests/deep/test_aided_pullin.py
_STEP_PEAK = {1: 1.0, 2: 0.456, 3: 0.310}


@njit(cache=True)
def _epoch_inputs(j, tj, cs, active, pp, rp, ap, code_pad, phase_pad, lw, s_start, s_mid, lam, chip_m, T,
                  cn0_tab, bits, no_sig, a_f, a_fd, a_cd, a_tau, tau, ph, fd, cn0, bit, edges):
    """Signal truth and aiding of one aiding interval for every channel (the loop's step 2,
    module doc), into preallocated (n_out, nch) arrays. Edges t_j + m T (m = 0..n_out) by
    the 4-point Lagrange weights ``lw`` on rows j..j+3 of the padded tables; ``edges``
    (3, nch) returns code at the last edge, phase at the first and last edges (m)."""
    n_out = s_start.shape[0]
    nch = cs.shape[0]
    ce = np.empty(n_out + 1)
    pe = np.empty(n_out + 1)
    for c in range(nch):
        s = cs[c]
        for m in range(n_out + 1):
            a = 0.0
            b = 0.0
            for q in range(4):
                a += lw[m, q] * code_pad[j + q, s]
                b += lw[m, q] * phase_pad[j + q, s]
            ce[m] = a
            pe[m] = b
        edges[0, c] = ce[n_out]
        edges[1, c] = pe[0]
        edges[2, c] = pe[n_out]
        cn = cn0_tab[j, s] if active[c] else no_sig
        for m in range(n_out):
            rr = rp[c] + ap[c] * s_start[m]
            a_f[m, c] = -rr / lam
            a_fd[m, c] = -ap[c] / lam
            a_cd[m, c] = -rr / chip_m
            a_tau[m, c] = (pp[c] + rp[c] * s_mid[m] + 0.5 * ap[c] * s_mid[m] * s_mid[m]) / chip_m
            tau[m, c] = 0.5 * (ce[m + 1] + ce[m]) / chip_m
            ph[m, c] = -0.5 * (pe[m + 1] + pe[m]) / lam
            fd[m, c] = -(pe[m + 1] - pe[m]) / (lam * T)
            cn0[m, c] = cn
            bit[m, c] = bits[s, int(np.floor((tj + s_start[m]) / 0.02 + 1e-9))]


# ----------------------------------------------------------------------------- the engine
@dataclass(kw_only=True)
class DeepResult:
    """Output of :func:`run_deep`. Histories per output epoch t (E,) and channel (E, nch):
    ``sat`` (index into ``sats``, -1 free), ``dphi_cyc`` true carrier-phase error (signal
    minus replica, relative to the end of settling; NaN before), ``lock`` (detector),
    ``used`` (measurement given to the filter), ``cn0_est``, ``pr_err_m`` (measured minus
    true pseudorange), ``prr_err_m_s``; ``lost_events`` count, ``lock_kept`` verdict
    (module doc), the filter result and errors, wall time."""

    config: DeepConfig
    sats: tuple
    t: np.ndarray
    sat: np.ndarray
    dphi_cyc: np.ndarray
    lock: np.ndarray
    used: np.ndarray
    cn0_est: np.ndarray
    pr_err_m: np.ndarray
    prr_err_m_s: np.ndarray
    n_reacq: int
    n_slips: int
    lock_kept: bool
    filter_result: object
    errors: dict
    wall_s: float
    stats: dict = field(default_factory=dict)
    df_hz: np.ndarray | None = None
    adr_err_m_s: np.ndarray | None = None   # vector_pll: per ADR window, measured minus true
                                            # centroid range rate (truth check), NaN elsewhere
    adr_sigma_m_s: np.ndarray | None = None  # its model sigma (deep/adr.py)


def _acq_init(sim, cache, rng, pos_sigma=10.0):
    """Filter initial state (truth + alignment errors) with the clock from acquisition-grade
    pseudoranges at t = 0 (pipeline.initial_state)."""
    from .. import pipeline as pl
    tb = sim.table
    geo0 = cache.geometry(0.0, sim.truth.r_l[0], sim.truth.v_l[0])
    S = len(tb.sats)
    ok = tb.visible[0] & geo0["valid"]
    pr = tb.pr_code[0] + C_LIGHT * (geo0["clk"] - geo0["tgd"]) + 10.0 * rng.standard_normal(S)
    prr_true = (tb.pr_phase[1] - tb.pr_phase[0]) * tb.rate_hz
    prr = prr_true + C_LIGHT * geo0["drift"] + 0.3 * rng.standard_normal(S)
    ep = GnssEpochs(idx=np.array([1]), sat_pos=geo0["r_s"][None], sat_vel=geo0["v_s"][None], pr=pr[None],
                    prr=prr[None], pr_sigma=np.full((1, S), 10.0), prr_sigma=np.full((1, S), 0.3), ok=ok[None],
                    sats=tb.sats)
    return pl.initial_state(sim, rng, ep)


def _filter_config(sim, filter_cfg):
    """The filter configuration: the scenario's, with the clock process noise of the
    receiver's oscillator (the filter assumes the oscillator it has) unless given."""
    sc = sim.scenario
    fcfg = filter_cfg or sc.filter
    if filter_cfg is None:
        osc = sc.gnss.errors.clock.oscillator
        fcfg = dataclasses.replace(fcfg, clk_h0=osc.h0, clk_hm2=osc.h_m2)
    if fcfg.frame != "l":
        raise ValueError("run_deep: the deep-coupling engine works in the launch frame 'l'")
    return fcfg


class _ClosedLoop:
    """State of one closed deep-coupling run (:func:`run_deep`); one :meth:`epoch` per
    aiding interval, steps 1-4 of the module doc."""

    def __init__(self, sim, cfg: DeepConfig, seed, filter_cfg, source=None):
        self.sim, self.cfg = sim, cfg
        tb = self.tb = sim.table
        fcfg = _filter_config(sim, filter_cfg)
        ss = np.random.SeedSequence(0 if seed is None else seed) if not isinstance(seed, np.random.SeedSequence) else seed
        g_track, g_init = [np.random.default_rng(s) for s in ss.spawn(2)]
        lc = self.lc = loop_config(cfg)
        T, W = self.T, self.W = cfg.T_s, 1.0 / cfg.rate_hz
        tb = self.tb = resample_table(tb, cfg.rate_hz)
        n_out = self.n_out = lc.n_out
        dt = self.dt = sim.truth.dt
        self.step_imu = int(round(W / dt))
        if abs(self.step_imu * dt - W) > 1e-9:
            raise ValueError(f"aiding interval {W} s is not a multiple of the IMU interval {dt} s")
        t_end = (tb.n_epochs - 1) * W if cfg.t_end is None else min(cfg.t_end, (tb.n_epochs - 1) * W)
        E = int(np.floor(t_end / W + 1e-9))            # output epochs 1..E
        self.E = min(E, (sim.imu.dv_b.shape[0]) // self.step_imu)
        self.cache = InertialSatCache(sim.nav, tb.sats, sim.t0, sim.truth.frame, 0.0, t_end + 1.0)
        init = _acq_init(sim, self.cache, g_init)
        nch = self.nch = min(cfg.n_channels, len(tb.sats))
        self._make_filter(fcfg, init)
        self.lam, self.chip_m = lc.wavelength_m, lc.chip_m
        self.lw = _lagrange_weights(np.arange(n_out + 1) * T / W)          # (n_out+1, 4)
        self.s_start = np.arange(n_out) * T
        self.s_mid = self.s_start + 0.5 * T
        pad = lambda a: np.vstack([2 * a[0] - a[1], a, 2 * a[-1] - a[-2]])
        self.code_pad, self.phase_pad = pad(tb.pr_code), pad(tb.pr_phase)
        self.cn0_tab = _cn0_table(tb, cfg, lc)
        self.vector = cfg.mode in ("vector", "vector_pll")     # VDLL (the filter closes the code loop)
        self.vfll = cfg.mode == "vector"                        # open carrier loop, FLL measurement
        self.vpll = cfg.mode == "vector_pll"                    # phase-only feedback, ADR measurement
        self.adr_M = int(round(cfg.adr_window_s * cfg.rate_hz)) if self.vpll else 0
        self.adr_ref = np.zeros(nch)                            # Phi_hat at the chain start, cycles
        self.adr_psi = np.zeros(nch)                            # aiding phase since the chain start, cycles
        self.adr_prev = np.zeros(nch)                           # residual phase at the last window end
        self.adr_tprev = np.zeros(nch)                          # the same, true (check)
        self.adr_err = np.full(nch, np.nan)                     # last window: slope minus true slope, m/s
        self.adr_sig = np.full(nch, np.nan)                     # its model sigma, m/s
        self.adr_n = np.full(nch, -1, np.int64)                # intervals since the last window end (-1: no chain)
        self.n_adr = 0
        # white-FM clock noise averaged over the window, (m/s)^2: the filter's clock model (q =
        # c^2 h0/2 on cdt) has no such term in its rate cddt (deep/adr.py)
        self.adr_clk_var = C_LIGHT ** 2 * fcfg.clk_h0 / (2.0 * cfg.adr_window_s) if self.vpll else 0.0
        self.infl_pr = np.sqrt(max(1.0, cfg.rate_hz / (2.0 * cfg.dll_hz))) if cfg.r_inflation else 1.0
        self.infl_prr = np.sqrt(max(1.0, cfg.rate_hz / (2.0 * cfg.bn_hz))) if cfg.r_inflation else 1.0
        if self.vector:                         # open loops: no loop-filter time correlation
            self.infl_pr = self.infl_prr = 1.0
        self.f_range_hz = 0.25 / T              # atan cross/dot FLL: exact for |df| < 1/(4T)
        self.bad = np.zeros(nch, bool)          # vector: true error outside the discriminator range
        self.lock_prev = np.ones(nch, bool)
        # channel allocation at t = 0: visible, highest C/N0
        order = [s for s in np.argsort(-tb.cn0_dbhz[0]) if tb.visible[0, s]]
        self.ch_sat = np.full(nch, -1, np.int64)
        self.ch_sat[:min(nch, len(order))] = order[:nch]
        self.bank = FastBank([lc] * nch, None, g_track)
        self.use_pullin = (cfg.pullin_hz is not None and cfg.pullin_hz > lc.pll_bn_hz
                           and lc.carrier_loop == "closed")
        if self.use_pullin:
            self.row_narrow = self.bank.P[0].copy()
            self.row_wide = pack_params([dataclasses.replace(lc, pll_bn_hz=cfg.pullin_hz)])[0][0]
            # narrow start: the phase-lock indicator does not judge during the pull-in
            # (settle_s; the receiver's pull-in state), the code-lock detector does
            self.row_hold = self.row_narrow.copy()
            self.row_hold[kn.P_NLOST] = 1e9
        self.row_kind = np.zeros(nch, np.int64)   # 0 narrow, 1 wide, 2 narrow with the PLI on hold
        self.wide = np.zeros(nch, bool)
        self.narrow_start = np.zeros(nch, bool)  # (re)initialised at the tracking bandwidth (aided pull-in)
        self.n_aided_starts = self.n_wide_starts = 0
        if self.use_pullin and cfg.aided_pullin and lc.carrier_aiding:
            # narrow start allowed when the peak phase transient of a 3-sigma Doppler step,
            # k_n 2 pi 3 sigma_f / w0 (rad), stays below aided_pullin_rad (package doc)
            self.sigma_f_max = (cfg.aided_pullin_rad * natural_frequency(lc.pll_order, lc.pll_bn_hz)
                                / (6.0 * np.pi * _STEP_PEAK[lc.pll_order]))
        else:
            self.sigma_f_max = -1.0
        self.since = np.zeros(nch)              # time since (re)initialisation, s
        self.narrow_for = np.zeros(nch)         # time at the final (narrow) bandwidth, s
        self.ref_phase = np.full(nch, np.nan)   # phase error at end of settling, cycles
        self.nreacq_prev = np.zeros(nch)
        self.n_reacq = self.n_slips = 0
        self.vis = tb.visible
        self.settle_ep = int(round(cfg.settle_s / W))
        self.guard = int(round(0.5 / W))
        self.j_count0 = int(round(((cfg.initial_wide_s if self.use_pullin else 0.0) + cfg.settle_s) / W))
        self.assign_every = max(1, int(round(cfg.assign_period_s / W)))
        self.assigned_j = np.zeros(nch, np.int64)   # epoch of the channel's (satellite) assignment
        self.dv_b = np.ascontiguousarray(sim.imu.dv_b)
        S_all = len(tb.sats)
        self.geo_s = np.empty((self.G, S_all, 7))
        self.geo_3 = np.empty((self.G, S_all, 3, 3))
        self.ep_arrays = [np.empty((n_out, nch)) for _ in range(9)]
        self.edges = np.empty((3, nch))
        # ultra with known data bits: wiped off before the correlator output reaches the loop
        known = cfg.mode == "ultra" and cfg.wipeoff == "known"
        self.bits_c = np.ones_like(tb.bits) if known else np.ascontiguousarray(tb.bits)
        self.reinit = cfg.verdict != "truth" and lc.carrier_loop == "closed"   # detectors re-initialise
        self.hist = _History(self.E if cfg.record else 1, nch)
        self.source = None if source is None else source.bind(self)   # correlators from samples

    def _make_filter(self, fcfg, init):
        """Centralized FilterSession or Carlson federated session (module doc)."""
        sim, cfg, nch = self.sim, self.cfg, self.nch
        dt, frame, imu = sim.truth.dt, sim.truth.frame, sim.imu
        if cfg.filter == "federated":           # local g closes the loops of channels i = g mod G
            G = min(cfg.fed_groups, nch)
            self.grp = np.arange(nch) % G
            self.ses = FederatedSession(frame, imu.dtheta_b, imu.dv_b, dt, init, fcfg, sim.scenario.imu,
                                        [np.nonzero(self.grp == g)[0] for g in range(G)],
                                        fusion_every=int(round(cfg.fusion_period_s * cfg.rate_hz)),
                                        reset=cfg.fed_reset)
            self.navs = [self.ses.local_nav(g) for g in range(G)]
        else:
            G = 1
            self.grp = np.zeros(nch, np.int64)
            self.ses = FilterSession(frame, imu.dtheta_b, imu.dv_b, dt, init, fcfg, sim.scenario.imu)
            self.navs = [self.ses.nav_s]
        self.G = G

    def counted(self, j, i) -> bool:
        """Whether a loss on channel i at epoch j counts for the lock verdict (:func:`_counted`)."""
        return bool(self.ch_sat[i] >= 0 and _counted(self.vis, j, self.cs[i], self.settle_ep, self.guard,
                                                     max(self.j_count0, self.assigned_j[i] + self.settle_ep + self.guard)))

    def aiding_covariance(self, i):
        """Covariance of the navigation solution that aids channel i (None: not exposed).
        Centralized: the filter's P. Federated (channel i aided by local g = i mod G): right
        after a fusion-reset (and at the start) local g's nominal state *is* the fused one,
        whose covariance is the master's P_f (the local's own P_f / beta_g is Carlson's
        information-sharing inflation, not its uncertainty); between fusions, or without
        reset, local g's own P_g (its conservative bound, module doc of
        :mod:`deepnav.estimation.federated`)."""
        ses = self.ses
        if self.G == 1:
            return getattr(ses, "P", None)
        if ses.n_epochs == 0 or (ses.reset and ses.n_epochs % ses.fusion_every == 0):
            return ses.P
        return ses.locals[self.grp[i]].P

    def doppler_sigma_hz(self, i) -> float:
        """1-sigma bound on the predicted-Doppler error of channel i from the covariance of
        its aiding solution (:meth:`aiding_covariance`):
        ``(sqrt(lambda_max(P_vv)) + sqrt(P_cddt)) / lambda`` (triangle inequality on the
        line-of-sight rate ``u.dv + dcddt``); inf if the filter does not expose it."""
        P, L = self.aiding_covariance(i), getattr(self.ses, "L", None)
        if P is None or L is None:
            return float("inf")
        sl = L.slices
        vv = P[sl["vel"], sl["vel"]]
        kd = sl["clock"].start + 1
        return float((np.sqrt(max(np.linalg.eigvalsh(vv)[-1], 0.0)) + np.sqrt(max(P[kd, kd], 0.0))) / self.lam)

    def _start_bandwidth(self, i, j):
        """Navigation-aided pull-in: after the initial convergence an aided channel starts at
        its tracking bandwidth when the prediction's Doppler sigma allows it (package doc)."""
        ok = self.sigma_f_max > 0.0 and j * self.W >= self.cfg.initial_wide_s
        self.narrow_start[i] = ok and self.doppler_sigma_hz(i) <= self.sigma_f_max
        if j > 0:
            if self.narrow_start[i]:
                self.n_aided_starts += 1
            else:
                self.n_wide_starts += 1

    def init_channel(self, i, s, j):
        """(Re)initialise channel i on satellite s from the prediction (no search)."""
        lc, g = self.lc, self.grp[i]
        row = init_state([lc], np.array([self.pr_pg[g, s] / self.chip_m]),
                         0.0 if lc.carrier_aiding else -self.prr_pg[g, s] / self.lam,
                         -self.pr_pg[g, s] / self.lam, 40.0,
                         fdot_hz_s=0.0 if lc.carrier_aiding else -self.acc_pg[g, s] / self.lam, t0_s=j * self.W)
        self.bank.reset_channel(i, row[0])
        self.since[i] = 0.0
        self.narrow_for[i] = 0.0
        self.ref_phase[i] = np.nan
        self.nreacq_prev[i] = 0.0
        self._start_bandwidth(i, j)

    def predict(self, j):
        """Step 1: prediction from the filter state at t_j (federated: channel i from its local)."""
        tj = j * self.W
        dvl = self.dv_b[max(self.ses.k, 1) - 1]
        for g in range(self.G):
            self.cache.geometry_into(tj, self.navs[g], dvl, self.dt, self.geo_s[g], self.geo_3[g])
        geo_s = self.geo_s
        clk_g = (np.array([[nv[CLK_LO], nv[CLK_LO + 1]] for nv in self.navs]) if self.G > 1
                 else self.navs[0][CLK_LO:CLK_HI][None])
        self.dts_g = geo_s[:, :, 3] - geo_s[:, :, 5]                          # (G, S) s
        self.pr_pg = geo_s[:, :, 0] + clk_g[:, :1] - C_LIGHT * self.dts_g
        self.prr_pg = geo_s[:, :, 1] + clk_g[:, 1:] - C_LIGHT * geo_s[:, :, 4]
        self.acc_pg = geo_s[:, :, 2]

    def manage_channels(self, j):
        """Channel allocation (set satellites freed, risen ones assigned), re-initialisation
        of unaided channels after a declared loss, bandwidth schedule."""
        ch_sat, vis, nch, cfg = self.ch_sat, self.vis, self.nch, self.cfg
        if j == 0:
            for i in range(nch):
                if ch_sat[i] >= 0:
                    self.init_channel(i, ch_sat[i], j)
        elif j % self.assign_every == 0:
            for i in range(nch):
                if ch_sat[i] >= 0 and not vis[j, ch_sat[i]]:
                    ch_sat[i] = -1
            free = [i for i in range(nch) if ch_sat[i] < 0]
            if free:
                cand = [s for s in np.argsort(-self.tb.cn0_dbhz[j]) if vis[j, s] and s not in ch_sat]
                for i, s in zip(free, cand):
                    ch_sat[i] = s
                    self.init_channel(i, s, j)
                    self.assigned_j[i] = j
        self.cs = np.where(ch_sat >= 0, ch_sat, 0)
        # re-initialisation from the prediction after a declared loss (unaided; aided channels
        # whose loss is declared in the last interval of a window, always the case when the
        # window holds one interval, T = W, which the kernel cannot re-initialise itself)
        if j > 0 and self.reinit:
            for i in np.nonzero(~self.bank.locked)[0]:
                self.init_channel(i, self.cs[i], j)
                self.n_reacq += int(self.counted(j, i))
        grp, cs = self.grp, self.cs
        self.pp, self.rp, self.ap = self.pr_pg[grp, cs], self.prr_pg[grp, cs], self.acc_pg[grp, cs]
        if self.vector:
            self.bank.set_delay_chips(self.pp / self.chip_m)
        if self.use_pullin:                     # bandwidth schedule: wide during pull-in
            want = ((self.since < cfg.pullin_s) & ~self.narrow_start) | (j * self.W < cfg.initial_wide_s)
            kind = np.where(want, 1, np.where(self.narrow_start & (self.since < cfg.settle_s), 2, 0))
            for i in np.nonzero(kind != self.row_kind)[0]:
                self.bank.P[i] = (self.row_narrow, self.row_wide, self.row_hold)[kind[i]]
            self.row_kind = kind
            self.wide = want
            self.narrow_for[want] = 0.0

    def track(self, j):
        """Steps 2-3: aiding and signal truth over the interval, the channels over it;
        kernel re-initialisations (aided) counted. Returns the bank output."""
        a_f, a_fd, a_cd, a_tau, tau_t, ph_t, fd_t, cn0_t, bit_t = self.ep_arrays
        _epoch_inputs(j, j * self.W, self.cs, self.ch_sat >= 0, self.pp, self.rp, self.ap, self.code_pad,
                      self.phase_pad, self.lw, self.s_start, self.s_mid, self.lam, self.chip_m, self.T,
                      self.cn0_tab, self.bits_c, NO_SIGNAL_DBHZ, a_f, a_fd, a_cd, a_tau, tau_t, ph_t, fd_t,
                      cn0_t, bit_t, self.edges)
        self.th_start = self.bank.phase_cyc.copy()
        if self.source is None:                 # correlator-level model (the fast path)
            o = self.bank.step_arrays(tau_t, ph_t, fd_t, cn0_t, bit_t, a_f, a_fd, a_cd, a_tau)
        else:                                   # sample-level correlators (deep/samples.py)
            o = self.source.step_arrays(j, tau_t, ph_t, fd_t, cn0_t, bit_t, a_f, a_fd, a_cd, a_tau)
        self.since += self.W
        self.narrow_for += self.W
        nre = self.bank.reinitialisations
        for i in np.nonzero(nre > self.nreacq_prev)[0]:
            self.n_reacq += int(self.counted(j, i))
            self.since[i] = 0.0
            self.narrow_for[i] = 0.0
            self.ref_phase[i] = np.nan
            self._start_bandwidth(i, j)
        self.nreacq_prev[:] = nre
        return o

    def check_lock(self, j, o):
        """Loss of lock at t_{j+1} (module doc, "Loss of lock"): from truth (``n_slips``),
        the true errors against the discriminator ranges; from the detectors (``n_reacq``),
        a re-initialisation they caused or, when they do not re-initialise (vector,
        ``verdict='truth'``), a drop of their flag. Returns (settled, phase error rel. to
        settling, window-mean frequency error)."""
        code_last, ph_first, ph_last = self.edges
        lam, bank, W = self.lam, self.bank, self.W
        dphi = -ph_last / lam - bank.phase_cyc
        df_true = -(ph_last - ph_first) / (lam * W) - (bank.phase_cyc - self.th_start) / W
        eps_end = code_last / self.chip_m - bank.delay_chips
        settled = self.since >= self.cfg.settle_s
        if self.vfll:                           # open carrier loop: phase is not tracked
            car_bad = np.abs(df_true) > self.f_range_hz
            rel = np.full(self.nch, np.nan)
        else:
            # reference: settled and settle_s at the final bandwidth (after the pull-in transient)
            setref = settled & (self.narrow_for >= self.cfg.settle_s) & np.isnan(self.ref_phase)
            self.ref_phase[setref] = dphi[setref]
            rel = dphi - self.ref_phase
            car_bad = np.abs(rel) > self.cfg.pullin_cyc
        now_bad = settled & (car_bad | (np.abs(eps_end) > 0.5))
        dropped = settled & self.lock_prev & ~o.lock
        for i in np.nonzero(now_bad & ~self.bad)[0]:
            self.n_slips += int(self.counted(j, i))
        if not self.reinit and self.cfg.detector_losses:
            for i in np.nonzero(dropped)[0]:
                self.n_reacq += int(self.counted(j, i))
        if not self.vfll:                       # count each slip once: new reference
            self.ref_phase[now_bad] = dphi[now_bad]
            now_bad = now_bad & ~car_bad
        self.bad = now_bad
        self.lock_prev = o.lock.copy()
        return settled, rel, df_true

    def lost(self) -> bool:
        """A counted loss of lock under the configured verdict."""
        v = self.cfg.verdict
        return bool((self.n_slips and v != "detector") or (self.n_reacq and v != "truth"))

    def measure(self, j, o, settled):
        """Step 4: the channels' measurements as one GnssEpochs epoch into the filter.
        Returns (pr_meas, prr_meas, used)."""
        cfg, lam, chip_m, W, grp, cs = self.cfg, self.lam, self.chip_m, self.W, self.grp, self.cs
        if self.vector:
            pr_meas = o.pr_m + chip_m * o.code_disc_chips
            _, _, prs = self.bank.sigmas(o.cn0_dbhz)
        else:
            pr_meas = o.pr_m
            prs = o.pr_sigma_m
        prr_meas = o.prr_m_s + self.ap * W * 0.5
        if self.vfll:                           # vector FLL: NCO rate + measured residual
            prr_meas = prr_meas - lam * o.freq_disc_hz
        used = (self.ch_sat >= 0) & o.lock & settled & np.isfinite(pr_meas) & np.isfinite(prr_meas)
        prr_sig = np.maximum(o.prr_sigma_m_s * self.infl_prr, cfg.prr_sigma_floor_m_s)
        if self.vpll:
            prr_meas, prr_sig = self._adr(o, used)
        g3 = self.geo_3[grp, cs]                                              # (nch, 3, 3)
        a_s, drift_c = g3[:, 2], self.geo_s[grp, cs, 4]
        sp = g3[:, 0] + g3[:, 1] * W + 0.5 * a_s * W * W
        sv = g3[:, 1] + a_s * W
        dts1 = self.dts_g[grp, cs] + drift_c * W
        ep = GnssEpochs(idx=np.array([(j + 1) * self.step_imu]), sat_pos=sp[None], sat_vel=sv[None],
                        pr=(pr_meas + C_LIGHT * dts1)[None],
                        prr=(np.where(np.isfinite(prr_meas), prr_meas, 0.0) + C_LIGHT * drift_c)[None],
                        pr_sigma=np.maximum(prs * self.infl_pr, cfg.pr_sigma_floor_m)[None],
                        prr_sigma=prr_sig[None], ok=used[None])
        self.ses.advance((j + 1) * self.step_imu, ep)
        return pr_meas, prr_meas, used

    def _adr(self, o, valid):
        """Vector PLL (:mod:`deepnav.deep.adr`): per channel, the estimated mid-interval signal
        phase ``Phi_hat = theta_mid + e`` minus the aiding phase ``Psi`` (both accumulated from
        the start of the channel's chain of valid intervals); every M intervals the residual's
        change since the last window end gives the ADR range rate, referred to t_{j+1} through
        the aiding: ``rhodot = rhodot_p + rhoddot_p W - lambda dres / (M T)``. An invalid
        interval breaks the chain (restart, no ambiguity needed). Returns (prr (nch,) m/s,
        NaN without a measurement; sigma (nch,) m/s, 0 = no rate measurement this epoch)."""
        cfg, M, T, W = self.cfg, self.adr_M, self.T, self.W
        a_f, a_fd = self.ep_arrays[0][0], self.ep_arrays[1][0]
        phi = mid_phase_cyc(self.th_start, self.bank.phase_cyc, a_fd, T) + o.phase_disc_cyc
        prr, sig = np.full(self.nch, np.nan), np.zeros(self.nch)
        self.adr_n[~valid] = -1
        start = valid & (self.adr_n < 0)
        self.adr_ref[start] = phi[start]
        self.adr_psi[start] = 0.0
        psi_mid = self.adr_psi + a_f * 0.5 * T + a_fd * T * T / 8.0
        self.adr_psi += a_f * T + 0.5 * a_fd * T * T
        res = phi - self.adr_ref - psi_mid                      # cycles
        tres = self.ep_arrays[5][0] - self.adr_ref - psi_mid    # the same from the true phase (check)
        self.adr_prev[start], self.adr_tprev[start] = res[start], tres[start]
        self.adr_n[start] = 0
        cont = valid & ~start
        self.adr_n[cont] += 1
        full = cont & (self.adr_n >= M)
        self.adr_err[:] = np.nan
        self.adr_sig[:] = np.nan
        if full.any():
            f = adr_rate_hz(res[full], self.adr_prev[full], M, T)      # residual to the aiding, Hz
            prr[full] = (self.rp + self.ap * W)[full] - self.lam * f
            s_d = adr_rate_sigma_m_s(o.cn0_dbhz[full], T, M, self.lam)
            sig[full] = np.maximum(np.sqrt(s_d * s_d + self.adr_clk_var), cfg.adr_sigma_floor_m_s)
            # truth check (not used by the loop): measured minus true mean range rate
            self.adr_err[full] = -self.lam * (f - adr_rate_hz(tres[full], self.adr_tprev[full], M, T))
            self.adr_sig[full] = s_d
            self.adr_prev[full], self.adr_tprev[full] = res[full], tres[full]
            self.adr_n[full] = 0
            self.n_adr += int(full.sum())
        return prr, sig

    def epoch(self, j) -> bool:
        """One aiding interval [t_j, t_j + W]; False when the run stops (stop_on_loss)."""
        self.predict(j)
        self.manage_channels(j)
        o = self.track(j)
        settled, rel, df_true = self.check_lock(j, o)
        pr_meas, prr_meas, used = self.measure(j, o, settled)
        if self.cfg.stop_on_loss and self.lost():
            self.E = j + 1
            return False
        if self.cfg.record:
            self.hist.record(j, self, o, settled, rel, df_true, pr_meas, prr_meas, used)
        return True


def _cn0_table(tb, cfg, lc):
    """Per-epoch, per-satellite C/N0 of the signal (dB-Hz): link budget + offset, jammed,
    NO_SIGNAL_DBHZ where the satellite is not visible."""
    cn0_tab = tb.cn0_dbhz + cfg.cn0_offset_db
    if cfg.js_db is not None:
        cn0_tab = jammed_cn0_dbhz(cn0_tab, cfg.js_db, cfg.jammer_q, lc.chip_rate)
    return np.where(tb.visible, cn0_tab, NO_SIGNAL_DBHZ)


class _History:
    """Per-epoch, per-channel histories of a run (DeepResult fields)."""

    def __init__(self, H, nch):
        self.sat = np.full((H, nch), -1, np.int16)
        self.dphi = np.full((H, nch), np.nan, np.float32)
        self.df = np.full((H, nch), np.nan, np.float32)
        self.lock = np.zeros((H, nch), bool)
        self.used = np.zeros((H, nch), bool)
        self.cn0 = np.full((H, nch), np.nan, np.float32)
        self.pre = np.full((H, nch), np.nan, np.float32)
        self.prre = np.full((H, nch), np.nan, np.float32)
        self.adr_err = np.full((H, nch), np.nan, np.float32)
        self.adr_sig = np.full((H, nch), np.nan, np.float32)

    def record(self, j, lp, o, settled, rel, df_true, pr_meas, prr_meas, used):
        tb, cs, ch_sat, vis = lp.tb, lp.cs, lp.ch_sat, lp.vis
        self.sat[j] = ch_sat
        self.dphi[j] = np.where(settled & (ch_sat >= 0) & vis[min(j + 1, vis.shape[0] - 1), cs], rel, np.nan)
        self.df[j] = np.where(settled & (ch_sat >= 0), df_true, np.nan)
        self.lock[j] = o.lock
        self.used[j] = used
        self.cn0[j] = o.cn0_dbhz
        self.pre[j] = pr_meas - tb.pr_code[j + 1, cs]
        if lp.vpll:
            self.adr_err[j] = lp.adr_err
            self.adr_sig[j] = lp.adr_sig
        j2 = min(j + 2, tb.n_epochs - 1)      # central difference; one-sided at the table's end
        self.prre[j] = prr_meas - (tb.pr_phase[j2, cs] - tb.pr_phase[j, cs]) * tb.rate_hz / (j2 - j)

    def trimmed(self, E):
        return {k: v[:E] for k, v in vars(self).items()}


def run_deep(sim: DeepSim, cfg: DeepConfig = DeepConfig(), seed=None, filter_cfg=None,
             source=None) -> DeepResult:
    """One closed deep-coupling run over [0, t_end] (module doc). ``seed``: int or
    SeedSequence for the tracking noise and the initial errors. ``source``: None (the
    correlator-level model) or a correlator source such as
    :class:`deepnav.deep.samples.SampleSource` (E/P/L from generated IF samples)."""
    from .. import pipeline as pl
    wall0 = time.perf_counter()
    lp = _ClosedLoop(sim, cfg, seed, filter_cfg, source)
    for j in range(lp.E):
        if not lp.epoch(j):
            break
    E = lp.E
    kept = not lp.lost()
    res = lp.ses.result()
    errors = pl.compute_errors(sim, res)
    wall = time.perf_counter() - wall0
    rec = cfg.record
    t = (np.arange(E) + 1) * lp.W if rec else np.zeros(0)
    h = lp.hist.trimmed(E) if rec else vars(lp.hist)
    stats = {"epochs": E, "channels": lp.nch, "channel_epochs_1ms": E * lp.n_out * lp.nch,
             "wall_s": wall, "filter": cfg.filter, "local_filters": lp.G,
             "fusions": int(getattr(lp.ses, "n_fusions", 0)),
             "aided_narrow_starts": lp.n_aided_starts, "wide_starts": lp.n_wide_starts,
             "adr_measurements": lp.n_adr}
    return DeepResult(config=cfg, sats=lp.tb.sats, t=t, sat=h["sat"], dphi_cyc=h["dphi"], lock=h["lock"],
                      used=h["used"], cn0_est=h["cn0"], pr_err_m=h["pre"], prr_err_m_s=h["prre"],
                      n_reacq=lp.n_reacq, n_slips=lp.n_slips, lock_kept=kept, filter_result=res, errors=errors,
                      wall_s=wall, stats=stats, df_hz=h["df"], adr_err_m_s=h["adr_err"] if lp.vpll else None,
                      adr_sigma_m_s=h["adr_sig"] if lp.vpll else None)


def _counted(vis, j, s, settle_ep, guard, j0=0) -> bool:
    """Epoch j counts for the lock verdict if j >= settle + guard (the initial pull-in is
    excluded) and satellite s is visible from j - settle - guard to j + guard (rising and
    setting transients excluded)."""
    lo = j - settle_ep - guard
    if lo < 0 or j < j0:
        return False
    hi = min(vis.shape[0], j + guard + 1)
    return bool(vis[lo:hi, s].all())
