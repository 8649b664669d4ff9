"""Sample-level tracking: E/P/L correlators with carrier and code NCOs on IF samples,
closed through the discriminators and loop filters of :mod:`deepnav.tracking`.

Per channel and coherent interval k (samples n_k .. n_k + N_k - 1, n_k = n_0 + round(k T fs)),
with NCO state (theta, p) at n_k -- carrier phase theta (cycles, IF excluded) and
replica code phase p (chip index):

    carrier NCO   f = f_aid + f_loop              (Doppler, Hz; f_aid = 0 unaided)
                  mixer exp(-j 2 pi ((f_IF + f) t + theta)); inverted front end: f_IF - f, -theta,
                  and the correlator outputs conjugated
    code NCO      pdot = R_c (1 + f / f_c) - v_dll      (carrier-aided DLL; 'none': R_c - v_dll)
    correlators   E, P, L = sum_m x z_m c(p_m + d/2), c(p_m), c(p_m - d/2)
                  (:func:`deepnav.signals._kernels.correlate_kernel`), scaled to unit noise
                  variance per component: divided by sqrt(N sigma_n^2), sigma_n^2 from
                  :func:`noise_floor` (a correlator on an untracked code)
    discriminators and loop filters: ``tracking.discriminators`` (Costas atan, E-L power
                  over the smoothed A^2 estimate, cross/dot FLL) and
                  ``tracking.loopfilters`` (Kaplan gains, rectangular integrators)
    NCO update    theta += f N_k / fs,  p += pdot N_k / fs

Signs as in :mod:`deepnav.tracking`: in delay terms tau = R_c t - p, so the code error
eps = tau_signal - tau_replica = p_replica - p_signal (> 0: replica early) and the early
correlator c(p + d/2) sees R(eps + d/2); the prompt phase is phi_signal - theta.
The new f_loop and v_dll apply from the next interval (one-interval loop delay), as in
the correlator-level kernel. Measurements: the replica code phase and carrier phase at
interval starts (``code_phase_chips``, ``theta_cyc``), the NCO Doppler ``doppler_hz``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from deepnav.signals import _kernels as kn
from deepnav.signals.acquisition import GPS_CA, Signal
from deepnav.signals.frontend import Recording
from deepnav.tracking import discriminators as dsc
from deepnav.tracking.channel import LoopConfig
from deepnav.tracking.loopfilters import CarrierLoopFilter, CodeLoopFilter

__all__ = ["SampleTrackingOutput", "SampleChannels", "correlate", "correlate_reference", "noise_floor"]


def _split(x: np.ndarray):
    if np.iscomplexobj(x):
        return np.ascontiguousarray(x.real, dtype=np.float64), np.ascontiguousarray(x.imag, dtype=np.float64), True
    return np.ascontiguousarray(x, dtype=np.float64), np.zeros(1), False


def correlate(x, i0: int, n: int, fs: float, theta0, fnco, p0, prate, codes: list, d: float):
    """Unnormalised (IE, QE, IP, QP, IL, QL) per channel, (nch, 6): the kernel on
    samples i0 .. i0 + n - 1 (fnco the full NCO frequency incl. IF, Hz; prate chip/s)."""
    xr, xi, cplx = _split(np.asarray(x))
    tab, lens = kn.code_tables(codes)
    out = np.empty((len(codes), 6))
    nch = len(codes)
    kn.correlate_kernel(xr, xi, cplx, int(i0), int(n), float(fs), np.broadcast_to(theta0, nch).astype(float),
                        np.broadcast_to(fnco, nch).astype(float), np.broadcast_to(p0, nch).astype(float),
                        np.broadcast_to(prate, nch).astype(float), tab, lens, np.full(nch, 0.5 * d), out)
    return out


def correlate_reference(x, i0: int, n: int, fs: float, theta0, fnco, p0, prate, codes: list, d: float):
    """Plain numpy version of :func:`correlate` (tests the kernel)."""
    m = np.arange(n)
    out = np.empty((len(codes), 6))
    for c, code in enumerate(codes):
        L = code.size
        z = x[i0:i0 + n] * np.exp(-2j * np.pi * (np.asarray(theta0)[c] if np.ndim(theta0) else theta0)) \
            * np.exp(-2j * np.pi * np.broadcast_to(fnco, len(codes))[c] * m / fs)
        p = np.broadcast_to(p0, len(codes))[c] + np.broadcast_to(prate, len(codes))[c] * m / fs
        for j, off in enumerate((0.5 * d, 0.0, -0.5 * d)):
            s = z @ code[np.floor(np.mod(p + off, L)).astype(int)].astype(float)
            out[c, 2 * j], out[c, 2 * j + 1] = s.real, s.imag
    return out


def noise_floor(rec: Recording, signal: Signal = GPS_CA, exclude=(), n_blocks: int = 500) -> float:
    """Noise variance per component and per sample after the mixer (the unit-noise scale):
    ``mean |Y|^2 / (2 N)`` of a correlator with a code that is not tracked (a PRN absent
    from ``exclude``) at four IF offsets (12-46 kHz), over up to ``n_blocks`` code periods. Unlike the sample
    variance it excludes the signals' own power at their codes; the other satellites'
    signals stay in it (as multiple-access noise, as in a receiver)."""
    prn = next(p for p in reversed(signal.prns) if p not in set(exclude))
    N = int(round(rec.fs * signal.period_s))
    nb = max(1, min(n_blocks, rec.samples.size // N - 1))
    xr, xi, cplx = _split(rec.samples[: (nb + 1) * N])
    tab, lens = kn.code_tables([signal.code(prn)])
    out = np.empty((1, 6))
    acc = 0.0
    offs = (12345.0, -23456.0, 34567.0, -45678.0)
    for b in range(nb):
        for off in offs:
            kn.correlate_kernel(xr, xi, cplx, b * N, N, rec.fs, np.zeros(1), np.array([rec.fif + off]),
                                np.array([0.0]), np.array([signal.chip_rate]), tab, lens, np.array([0.5]), out)
            acc += out[0, 2] ** 2 + out[0, 3] ** 2
    return acc / (nb * len(offs)) / (2.0 * N)


@dataclass
class SampleTrackingOutput:
    """Per interval (K,) / (K, nch): start sample ``n``, unit-noise prompts ``IP``, ``QP``
    (and ``IE``..``QL``), discriminator outputs ``ep_cyc``, ``ec_chips``, ``ef_hz``, NCO
    ``doppler_hz``, replica ``code_phase_chips`` and ``theta_cyc`` at the interval start."""

    n: np.ndarray
    IE: np.ndarray
    QE: np.ndarray
    IP: np.ndarray
    QP: np.ndarray
    IL: np.ndarray
    QL: np.ndarray
    ep_cyc: np.ndarray
    ec_chips: np.ndarray
    ef_hz: np.ndarray
    doppler_hz: np.ndarray
    code_phase_chips: np.ndarray
    theta_cyc: np.ndarray

    def cn0_dbhz(self, T: float, last: int | None = None, estimator: str = "moments") -> np.ndarray:
        """C/N0 per channel from the (last) prompts: moments, or NWPR over 20-ms blocks."""
        ip = self.IP if last is None else self.IP[-last:]
        qp = self.QP if last is None else self.QP[-last:]
        out = np.empty(ip.shape[1])
        for c in range(ip.shape[1]):
            if estimator == "moments":
                out[c] = dsc.cn0_moments(ip[:, c], qp[:, c], T)
            else:
                m = int(round(0.02 / T))
                k = ip.shape[0] // m
                out[c] = dsc.cn0_nwpr(ip[:k * m, c].reshape(k, m), qp[:k * m, c].reshape(k, m), T)
        return out


class SampleChannels:
    """A bank of sample-level channels on one recording (see the module docstring).

    ``code_phase0_chips`` (nch,) received code phases at sample 0 and ``doppler0_hz`` (nch,)
    -- from acquisition -- initialise the NCOs at sample ``n_start``; ``noise_var`` the unit-noise
    scale (default: :func:`noise_floor`; fs/4 for the generator's real samples); the loops are those
    of ``config`` (:class:`deepnav.tracking.channel.LoopConfig`; ``code_aiding`` 'carrier'
    or 'none'; ``carrier_aiding`` needs the ``aid_doppler_hz`` of :meth:`run`).
    """

    def __init__(self, rec: Recording, prns, code_phase0_chips, doppler0_hz, config: LoopConfig,
                 signal: Signal = GPS_CA, n_start: int = 0, theta0_cyc=0.0, noise_var: float | None = None):
        if config.code_aiding not in ("carrier", "none"):
            raise ValueError("SampleChannels: code_aiding must be 'carrier' or 'none'")
        if config.carrier_loop != "closed":
            raise ValueError("SampleChannels: only the closed carrier loop is implemented")
        self.rec, self.cfg, self.sig = rec, config, signal
        self.prns = list(prns)
        nch = len(self.prns)
        self.codes = [signal.code(p) for p in self.prns]
        self.tab, self.lens = kn.code_tables(self.codes)
        self.xr, self.xi, self.cplx = _split(rec.samples)
        self.noise_var = noise_floor(rec, signal, exclude=self.prns) if noise_var is None else float(noise_var)
        f0 = np.broadcast_to(np.asarray(doppler0_hz, float), nch).copy()
        rate0 = signal.chip_rate * (1.0 + f0 / signal.carrier_hz)
        self.n = int(n_start)
        self.k = 0
        self.n0 = int(n_start)
        self.p = np.mod(np.broadcast_to(np.asarray(code_phase0_chips, float), nch) + rate0 * n_start / rec.fs,
                        self.lens)
        self.theta = np.broadcast_to(np.asarray(theta0_cyc, float), nch).copy()
        c = config
        c1p, c2p, c3p = c.pll_coeffs
        c2f, c3f = c.fll_coeffs
        self.carrier = CarrierLoopFilter(c.T, c1p, c2p, c3p, c2f, c3f, x2=f0 if not c.carrier_aiding else
                                         np.zeros(nch), x3=np.zeros(nch))
        self.f_loop = self.carrier.x2.copy()
        d1, d2 = c.dll_coeffs
        self.code = CodeLoopFilter(c.T, d1, d2, x=np.zeros(nch))
        self.v_dll = np.zeros(nch)
        self.a2 = np.full(nch, 2.0 * 10 ** 4.0 * c.T)        # A^2 starts at 40 dB-Hz
        self.prev = None

    def run(self, n_intervals: int, aid_doppler_hz=None, aid_rate_hz_s=None) -> SampleTrackingOutput:
        """Advance all channels ``n_intervals`` coherent intervals (fewer if the samples
        end); aiding arrays (K, nch) when ``config.carrier_aiding``."""
        c, fs, sig = self.cfg, self.rec.fs, self.sig
        nch = len(self.prns)
        K = n_intervals
        rec = {k: np.full((K, nch), np.nan) for k in ("IE", "QE", "IP", "QP", "IL", "QL", "ep", "ec", "ef",
                                                       "f", "p", "th")}
        nn = np.zeros(K, dtype=np.int64)
        alpha = min(1.0, c.T / c.amp_tau_s)
        out = np.empty((nch, 6))
        half = np.full(nch, 0.5 * c.spacing_chips)
        kk = 0
        for kk in range(K):
            n_a = self.n0 + int(round(self.k * c.T * fs))
            n_b = self.n0 + int(round((self.k + 1) * c.T * fs))
            if n_b > self.rec.samples.size:
                kk -= 1
                break
            N = n_b - n_a
            dt = N / fs
            f = self.f_loop.copy()
            if c.carrier_aiding:
                f = f + np.asarray(aid_doppler_hz)[kk]
                if aid_rate_hz_s is not None:
                    f = f + 0.5 * np.asarray(aid_rate_hz_s)[kk] * dt
            pdot = (sig.chip_rate * (1.0 + f / sig.carrier_hz) if c.code_aiding == "carrier"
                    else np.full(nch, sig.chip_rate)) - self.v_dll
            fnco = self.rec.fif + (-f if self.rec.inverted else f)
            th = -self.theta if self.rec.inverted else self.theta
            kn.correlate_kernel(self.xr, self.xi, self.cplx, n_a, N, fs, th, fnco, self.p, pdot, self.tab,
                                self.lens, half, out)
            o = out / np.sqrt(N * self.noise_var)
            if self.rec.inverted:
                o[:, 1::2] *= -1.0
            IE, QE, IP, QP, IL, QL = o.T
            pp = IP * IP + QP * QP
            self.a2 = self.a2 + alpha * (pp - 2.0 - self.a2)
            ep = dsc.pll_costas_atan(IP, QP)
            ef = np.zeros(nch)
            if c.fll_order > 0 and self.prev is not None:
                ef = dsc.fll_cross_dot(self.prev[0], self.prev[1], IP, QP, c.T, pilot=c.pll_disc == "pilot")
            if c.pll_disc == "pilot":
                ep = dsc.pll_atan2(IP, QP)
            self.prev = (IP, QP)
            a2n = np.maximum(self.a2, 1e-3)
            if c.dll_disc == "emlp_power":
                ec = dsc.dll_emlp_power(IE, QE, IL, QL, c.spacing_chips, a2n)
            elif c.dll_disc == "emlp_norm":
                ec = dsc.dll_emlp_normalized(IE, QE, IL, QL, c.spacing_chips)
            else:
                ec = dsc.dll_dot_product(IE, QE, IP, QP, IL, QL, a2n)
            for key, v in (("IE", IE), ("QE", QE), ("IP", IP), ("QP", QP), ("IL", IL), ("QL", QL), ("ep", ep),
                           ("ec", ec), ("ef", ef), ("f", f), ("p", self.p), ("th", self.theta)):
                rec[key][kk] = v
            nn[kk] = n_a
            self.f_loop = np.asarray(self.carrier.update(ep, ef), dtype=float)
            self.v_dll = np.asarray(self.code.update(ec), dtype=float)
            self.theta = self.theta + f * dt
            self.p = np.mod(self.p + pdot * dt, self.lens)
            self.k += 1
        m = kk + 1
        return SampleTrackingOutput(nn[:m], rec["IE"][:m], rec["QE"][:m], rec["IP"][:m], rec["QP"][:m],
                                    rec["IL"][:m], rec["QL"][:m], rec["ep"][:m], rec["ec"][:m], rec["ef"][:m],
                                    rec["f"][:m], rec["p"][:m], rec["th"][:m])
