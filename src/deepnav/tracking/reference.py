"""Plain-Python reference of the tracking channel (:class:`ReferenceChannel`,
:func:`run_reference`): the step of :mod:`deepnav.tracking.channel` written from its
module docstring with the reference loop filters of :mod:`deepnav.tracking.loopfilters`
and the numpy discriminators of :mod:`deepnav.tracking.discriminators`. The compiled
kernel (:mod:`deepnav.tracking._kernels`) is tested equal to it step by step; short runs
only."""
from __future__ import annotations

import math

import numpy as np

from deepnav.tracking import _kernels as kn
from deepnav.tracking import discriminators as dsc
from deepnav.tracking.channel import Aiding, LoopConfig, SignalTruth, _as_configs, _zeros_aiding, dll_gain_constant
from deepnav.tracking.correlator import bandlimited_autocorrelation, correlation_table, epl_noise_cholesky
from deepnav.tracking.detectors import pld_threshold
from deepnav.tracking.loopfilters import CarrierLoopFilter, CodeLoopFilter

__all__ = ["ReferenceChannel", "run_reference"]


class ReferenceChannel:
    """Plain-Python implementation of one channel's step (the kernel is tested against it).

    Written from the model in the module docstring with the reference loop filters of
    :mod:`loopfilters` and the numpy discriminators of :mod:`discriminators`.
    """

    def __init__(self, config: LoopConfig, state_row: np.ndarray):
        c = self.c = config
        s = state_row
        self.theta = s[kn.S_TH]
        self.tau = s[kn.S_TAU]
        c1p, c2p, c3p = c.pll_coeffs
        c2f, c3f = c.fll_coeffs
        self.car = CarrierLoopFilter(c.T, c1p, c2p, c3p, c2f, c3f, x2=s[kn.S_X2], x3=s[kn.S_X3])
        d1, d2 = c.dll_coeffs
        self.cod = CodeLoopFilter(c.T, d1, d2, x=s[kn.S_XC])
        self.f_loop = s[kn.S_FL]
        self.v_dll = s[kn.S_VC]
        self.prev = None
        self.a2 = s[kn.S_AMP2]
        self.alin, self.nlin = s[kn.S_ALIN], int(s[kn.S_NLIN])
        self.pld = s[kn.S_PLD]
        self.locked = s[kn.S_LOCK] > 0.5
        self.lowcnt = 0
        self.cn0 = s[kn.S_CN0]
        self.L = epl_noise_cholesky(c.spacing_chips, c.bw_chips)
        self.kdll = dll_gain_constant(c)
        if c.bw_chips is not None:
            x0, dx, tab = correlation_table(c.bw_chips)
            xs = x0 + dx * np.arange(tab.size)
            sg = 1.0 / np.sqrt(float(bandlimited_autocorrelation(0.0, c.bw_chips)))
            self.R = lambda x: sg * np.interp(x, xs, tab, left=0.0, right=0.0)
        else:
            self.R = lambda x: np.maximum(0.0, 1.0 - np.abs(x))
        self.blk_i, self.blk_q = [], []
        self.np_list = []
        self.win_p = []
        self.out_ec, self.out_ep, self.out_ef = [], [], []
        self.theta0 = self.theta
        self.t = s[kn.S_T]
        self.nreacq = 0

    def step(self, tau_s, th_s, f_s, cn0_dbhz, bit, aid, w, noise_scale=1.0):
        """One interval. ``aid`` = (f, fdot, cdop, tau) or None; ``w`` six N(0,1) draws.
        Returns (diag row (NG,), output row (NO,) or None)."""
        c = self.c
        T = c.T
        if c.carrier_aiding:
            f0 = aid[0] + self.f_loop
            fdot = aid[1]
        else:
            f0, fdot = self.f_loop, 0.0
        fbar = f0 + 0.5 * fdot * T
        th_mid = self.theta + 0.5 * f0 * T + fdot * T * T / 8.0
        if c.code_aiding == "external":
            taudot = -aid[2] + self.v_dll
        elif c.code_aiding == "carrier":
            taudot = -fbar * c.chip_rate / c.carrier_hz + self.v_dll
        else:
            taudot = self.v_dll
        tau_mid = self.tau + 0.5 * taudot * T
        eps = tau_s - tau_mid
        dphi = th_s - th_mid
        df = f_s - fbar
        amp = math.sqrt(2.0 * 10.0 ** (0.1 * cn0_dbhz) * T) * float(np.sinc(df * T)) * bit
        d = c.spacing_chips
        r = self.R(eps - np.array([-0.5 * d, 0.0, 0.5 * d]))
        nI = noise_scale * (self.L @ w[:3])
        nQ = noise_scale * (self.L @ w[3:])
        I = amp * r * math.cos(2 * math.pi * dphi) + nI
        Q = amp * r * math.sin(2 * math.pi * dphi) + nQ
        IE, IP, IL = I
        QE, QP, QL = Q
        pp = IP * IP + QP * QP
        self.a2 = self.a2 + min(1.0, T / c.amp_tau_s) * (pp - 2.0 * noise_scale ** 2 - self.a2)
        a2n = max(self.a2, 1e-3)
        self.nlin += 1
        self.alin += max(1.0 / self.nlin, min(1.0, T / c.amp_tau_s)) * (pp - 2.0 * noise_scale ** 2 - self.alin)
        if c.pll_disc == "pilot_linear":
            ep = float(dsc.pll_linear(QP, self.alin))
        else:
            ep = float(dsc.pll_atan2(IP, QP) if c.pll_disc == "pilot" else dsc.pll_costas_atan(IP, QP))
        ef = 0.0
        copen = c.carrier_loop == "open"
        if (c.fll_order > 0 or copen) and self.prev is not None:
            ef = float(dsc.fll_cross_dot(self.prev[0], self.prev[1], IP, QP, T,
                                         pilot=c.pll_disc != "costas"))
        self.prev = (IP, QP)
        # the discriminator functions are unit-slope for the ideal triangle; rescale them
        # by k / k_ideal for a band-limited correlation (k from dll_gain_constant)
        if c.dll_disc == "emlp_norm":
            ec = float(dsc.dll_emlp_normalized(IE, QE, IL, QL, d)) * self.kdll / (0.25 * (2.0 - d))
        elif c.dll_disc == "emlp_power":
            ec = float(dsc.dll_emlp_power(IE, QE, IL, QL, d, a2n)) * self.kdll * 4.0 * (1.0 - 0.5 * d)
        else:
            ec = float(dsc.dll_dot_product(IE, QE, IP, QP, IL, QL, a2n)) * self.kdll * 2.0
        if not copen:
            self.f_loop = self.car.update(ep, ef)
        self.v_dll = self.cod.update(ec)
        self.theta += f0 * T + 0.5 * fdot * T * T
        self.tau += taudot * T
        self.t += T
        # lock detector / C/N0 over 20-ms blocks
        self.blk_i.append(IP)
        self.blk_q.append(QP)
        self.win_p.append(pp)
        if len(self.blk_i) == c.m_blk:
            bi, bq = np.array(self.blk_i), np.array(self.blk_q)
            if c.pld_kind == "ratio":
                ind = float(dsc.phase_lock_indicator(bi, bq))
            else:
                ah2 = max(self.alin, kn.LIN_A2_FLOOR)
                ind = float(dsc.phase_lock_indicator_normalised(bi, bq, ah2, pilot=c.pld_kind == "pilot_norm"))
            self.pld += min(1.0, 0.02 / c.pld_tau_s) * (ind - self.pld)
            self.np_list.append((bi.sum() ** 2 + bq.sum() ** 2) / np.sum(bi ** 2 + bq ** 2))
            self.blk_i, self.blk_q = [], []
            thr = c.pld_threshold
            if c.pld_p_fa is not None:
                a2r = max(self.alin, kn.LIN_A2_FLOOR)
                thr = pld_threshold(c.pld_p_fa, c.pld_tau_s, c.pld_kind, rho=c.m_blk * a2r / (2.0 * noise_scale ** 2))
            if not copen:
                if self.pld < thr:
                    self.lowcnt += 1
                else:
                    self.lowcnt = 0
                    self.locked = True
                if self.lowcnt >= c.lost_blocks:
                    self.locked = False
            if len(self.np_list) == c.kc_blk:
                if c.cn0_estimator == "nwpr":
                    mu = float(np.mean(self.np_list))
                    if mu > 1.0 and c.m_blk - mu > 0.0:
                        self.cn0 = 10.0 * math.log10((mu - 1.0) / (c.m_blk - mu) / T)
                elif c.cn0_estimator == "power":
                    ps = 0.5 * (float(np.mean(self.win_p)) - 2.0 * noise_scale ** 2)
                    self.cn0 = 10.0 * math.log10(ps / T) if ps > 1e-12 else -99.0
                else:
                    p = np.array(self.win_p)
                    m2, m4 = p.mean(), (p * p).mean()
                    if 2 * m2 * m2 - m4 > 0 and m2 - math.sqrt(2 * m2 * m2 - m4) > 0:
                        ps = math.sqrt(2 * m2 * m2 - m4)
                        self.cn0 = 10.0 * math.log10(ps / (m2 - ps) / T)
                if self.cn0 < c.cn0_lock_threshold_dbhz:
                    self.locked = False
                elif copen:
                    self.locked = True
                self.np_list, self.win_p = [], []
        self.out_ec.append(ec)
        self.out_ep.append(ep)
        self.out_ef.append(ef)
        orow = None
        if len(self.out_ec) == c.n_out:
            win = c.n_out * T
            orow = np.array([self.tau * c.chip_m, -c.wavelength_m * (self.theta - self.theta0) / win,
                             self.cn0, float(self.locked), np.mean(self.out_ec),
                             np.mean(self.out_ep), self.t, np.mean(self.out_ef)])
            self.out_ec, self.out_ep, self.out_ef = [], [], []
            self.theta0 = self.theta
        g = np.array([dphi, eps, df, IP, QP, self.pld, ep, ec, fbar])
        return g, orow

    def reinit_from_aiding(self, aid_next):
        """Loss of lock: zero the loops, code NCO to the predicted delay (start of interval)."""
        self.tau = aid_next[3] + 0.5 * aid_next[2] * self.c.T
        self.f_loop = 0.0
        self.car.x2 = self.car.x3 = 0.0
        self.cod.x = 0.0
        self.v_dll = 0.0
        self.prev = None
        self.pld = 1.0
        self.lowcnt = 0
        self.locked = True
        self.nreacq += 1


def run_reference(truth: SignalTruth, state: np.ndarray, configs, rng: np.random.Generator,
                  aiding: Aiding | None = None, noise_scale: float = 1.0):
    """Plain-Python run (short runs only). Returns (out (Kout, nch, NO), diag (K, nch, NG)).

    Draws the noise in the kernel's order: for each interval, for each channel, six normals.
    """
    K, nch = truth.shape
    cl = _as_configs(configs, nch)
    ad = aiding if aiding is not None else _zeros_aiding(K, nch)
    chans = [ReferenceChannel(cl[i], state[i]) for i in range(nch)]
    diag = np.zeros((K, nch, kn.NG))
    rows: list[list[np.ndarray]] = [[] for _ in range(nch)]
    for k in range(K):
        for i, ch in enumerate(chans):
            w = np.array([rng.standard_normal() for _ in range(6)])
            aid = (ad.doppler_hz[k, i], ad.doppler_rate_hz_s[k, i],
                   ad.code_doppler_chips_s[k, i], ad.tau_chips[k, i])
            g, orow = ch.step(truth.tau_chips[k, i], truth.phase_cyc[k, i], truth.doppler_hz[k, i],
                              truth.cn0_dbhz[k, i], truth.bit[k, i], aid, w, noise_scale)
            diag[k, i] = g
            if orow is not None:
                rows[i].append(orow)
            if (not ch.locked) and cl[i].reacquire and cl[i].carrier_aiding and cl[i].carrier_loop == "closed" \
                    and k + 1 < K:
                ch.reinit_from_aiding((ad.doppler_hz[k + 1, i], ad.doppler_rate_hz_s[k + 1, i],
                                       ad.code_doppler_chips_s[k + 1, i], ad.tau_chips[k + 1, i]))
    nrow = max(len(r) for r in rows)
    out = np.full((nrow, nch, kn.NO), np.nan)
    for i in range(nch):
        if rows[i]:
            out[:len(rows[i]), i] = np.array(rows[i])
    return out, diag
