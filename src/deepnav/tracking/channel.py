"""Aided tracking channels: correlator model + discriminators + loop filters + NCOs.

Driving inputs (computed elsewhere, e.g. from geometry), one value per coherent
interval k = 0..K-1 of length T, per channel: arrays of shape (K, nch)
(:class:`SignalTruth`):

* ``tau_chips``  code delay of the incoming signal at mid-interval, chips
                 (= true pseudorange / chip length, chip length = c / R_c)
* ``phase_cyc``  carrier phase of the incoming signal at mid-interval, cycles
                 (= -pseudorange / lambda + const: the phase falls as range grows)
* ``doppler_hz`` mean carrier Doppler over the interval, Hz, f_D = -rhodot / lambda
* ``cn0_dbhz``   carrier-to-noise density, dB-Hz (apply jamming before, see correlator)
* ``bit``        data-bit sign +/-1 (interval k starts at t = k T; bit edges at
                 multiples of 20 ms, so T in {1, 2, 4, 5, 10, 20} ms is bit-aligned)

Optional aiding (:class:`Aiding`, same shape): predicted Doppler ``doppler_hz`` (Hz)
and Doppler rate ``doppler_rate_hz_s`` (Hz/s) valid at the start of interval k, the
predicted code Doppler ``code_doppler_chips_s`` (chip/s, = f_D R_c / f_carrier,
i.e. -rhodot / chip length) and the predicted code delay ``tau_chips`` (mid-interval),
used only to re-initialise the code NCO after loss of lock (no search).

One step (interval k), per channel, with NCO state (theta_r, tau_r) at the start:

    carrier NCO:  f_k = f_aid,k + f_loop      (f_aid = 0 unaided),  fdot_k = fdot_aid,k
                  fbar = f_k + fdot_k T/2,  theta_mid = theta_r + f_k T/2 + fdot_k T^2/8
    code NCO:     taudot = -fbar R_c/f_c + v_dll (carrier-aided DLL), or
                  taudot = -cdop_aid,k + v_dll (external code aiding), or v_dll alone
                  tau_mid = tau_r + taudot T/2
    errors:       eps = tau_sig - tau_mid [chips],  dphi = phase_sig - theta_mid [cycles],
                  df = f_D - fbar [Hz]
    correlators:  I, Q of E/P/L from :mod:`deepnav.tracking.correlator` (unit noise)
    discriminators (unit slope, estimate eps, dphi, df): DLL (normalised E-L power,
                  E-L power / A^2_hat, or dot product / A^2_hat), Costas atan, pilot
                  atan2 or pilot linear Q / A_hat, FLL cross/dot between consecutive prompts
    loop filters: :mod:`deepnav.tracking.loopfilters` -> f_loop (Hz), v_dll (chip/s)
    NCO update:   theta_r += f_k T + fdot_k T^2/2,  tau_r += taudot T

The new f_loop and v_dll apply from the next interval (one-interval loop delay).
Every 20 ms (bit-aligned block of M = 20 ms / T prompts) the phase-lock indicator
cos(2 dphi)_hat = NBD/NBP is formed (``pld_kind='ratio'``; biased low at low C/N0 by the
factor M A^2 / (M A^2 + 2)) -- or, normalised by a signal-power estimate A^2_hat (the
running mean of |P|^2 - 2 sigma^2 from the channel start, then smoothed over amp_tau_s),
NBD / (M A_hat)^2 (``'costas_norm'``, unbiased cos 2 dphi) or NBI / (M A_hat)
(``'pilot_norm'``, known bits: unbiased cos dphi) -- and low-pass filtered; when it stays below the
threshold (fixed ``pld_threshold``, or designed for a false-alarm probability ``pld_p_fa``
per block, :func:`deepnav.tracking.detectors.pld_threshold`) for ``lost_blocks`` blocks, or when the C/N0 estimate (code-lock detector)
falls below ``cn0_lock_threshold_dbhz``, the channel declares loss of lock, and if it is
carrier-aided and ``reacquire`` is set, the loop states are zeroed (NCO frequency =
aiding) and the code NCO is set to the predicted delay. The C/N0 estimate (narrow-to-
wide power ratio over the blocks, moments M2M4, or ``power``: the prompt power over the
known noise floor, ``C/N0 = (mean |P|^2 - 2 sigma^2) / (2 T)`` with sigma^2 = 1 the noise variance
per component, the detector statistic of :mod:`deepnav.tracking.detectors`) is refreshed
every ``cn0_window_s``.

Measurements (every 1/output_rate_hz, at the window end t):

    pseudorange       rho_hat    = tau_r(t) c / R_c                          [m]
    pseudorange rate  rhodot_hat = -lambda (theta_r(t) - theta_r(t - W)) / W  [m/s]
                      (mean over the window W, i.e. tagged at t - W/2)

with sigmas from the estimated C/N0 and the exact noise gains of the discrete loops
(:mod:`deepnav.tracking.theory`).

Open carrier loop (``carrier_loop='open'``, the vector FLL of deep coupling): f_loop = 0
always (no loop filter; the carrier NCO is the aiding alone), the cross/dot FLL
discriminator e_f is formed every interval and averaged over the output window
(``freq_disc_hz``), so ``-lambda (f_NCO,mean + mean e_f)`` is the rate measurement
(sigma :func:`vfll_freq_sigma_hz`); the phase-lock indicator is ignored (the phase is not
tracked) and the lock flag is the C/N0 detector's alone; no re-initialisation (the NCOs
follow the aiding anyway).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy.stats import norm

from deepnav.constants import C_LIGHT, CA_CHIP_RATE, F_L1
from deepnav.tracking import _kernels as kn
from deepnav.tracking import theory
from deepnav.tracking.correlator import (
    bandlimited_autocorrelation,
    bandlimited_autocorrelation_slope,
    correlation_table,
    epl_noise_cholesky,
)
from deepnav.tracking.loopfilters import dll_gains, fll_gains, pll_gains

_DLL_KINDS = {"emlp_norm": 0, "emlp_power": 1, "dot": 2}
_PLL_KINDS = {"costas": 0, "pilot": 1, "pilot_linear": 2}
_CODE_AID = {"none": 0, "carrier": 1, "external": 2}
_CN0_EST = {"nwpr": 0, "moments": 1, "power": 2}
_PLD_KINDS = {"ratio": 0, "costas_norm": 1, "pilot_norm": 2}


@dataclass(frozen=True)
class LoopConfig:
    """Tracking-channel parameters (SI; bandwidths are one-sided noise bandwidths, Hz)."""

    T: float = 1e-3                      # coherent interval, s (divides 20 ms)
    pll_order: int = 3                   # 0 (pure FLL), 1, 2, 3
    pll_bn_hz: float = 15.0
    fll_order: int = 0                   # 0 (none), 1, 2 (FLL assist)
    fll_bn_hz: float = 10.0
    dll_order: int = 1                   # 1 (carrier/externally aided), 2
    dll_bn_hz: float = 1.0
    spacing_chips: float = 1.0           # early-late spacing d
    dll_disc: str = "emlp_power"         # 'emlp_norm', 'emlp_power', 'dot'
    pll_disc: str = "costas"             # 'costas' (data), 'pilot' (atan2), 'pilot_linear' (Q / A_hat)
    code_aiding: str = "carrier"         # 'carrier', 'external', 'none'
    carrier_aiding: bool = False         # external Doppler / Doppler-rate aiding
    carrier_loop: str = "closed"         # 'closed' (PLL/FLL) or 'open' (vector FLL: NCO = aiding only)
    pld_threshold: float = 0.5           # on filtered cos(2 dphi) (fixed; unused with pld_p_fa)
    pld_p_fa: float | None = None        # threshold designed for this false-alarm prob. per 20-ms block
                                         # (tracking.detectors.pld_threshold); None: fixed pld_threshold
    pld_tau_s: float = 0.1               # PLD smoothing time constant
    pld_kind: str = "ratio"              # 'ratio' NBD/NBP; 'costas_norm' NBD/(m A_hat)^2; 'pilot_norm' NBI/(m A_hat)
    lost_blocks: int = 5                 # 20-ms blocks below threshold -> loss of lock
    reacquire: bool = True
    amp_tau_s: float = 1.0               # smoothing of the signal-power estimate
    cn0_estimator: str = "nwpr"          # 'nwpr', 'moments' or 'power' (known noise floor)
    cn0_window_s: float = 1.0
    cn0_lock_threshold_dbhz: float = 20.0  # code-lock detector: C/N0 estimate below -> lost
    output_rate_hz: float = 100.0
    carrier_hz: float = F_L1
    chip_rate: float = CA_CHIP_RATE
    frontend_bw_hz: float | None = None  # two-sided RF bandwidth; None: ideal (infinite)

    def __post_init__(self):
        m = 0.02 / self.T
        if abs(m - round(m)) > 1e-9 or round(m) < 1:
            raise ValueError(f"LoopConfig.T={self.T}: must divide 20 ms (bit-aligned integration)")
        n_out = 1.0 / (self.output_rate_hz * self.T)
        if abs(n_out - round(n_out)) > 1e-9 or round(n_out) < 1:
            raise ValueError(f"LoopConfig.output_rate_hz={self.output_rate_hz}: 1/rate must be a"
                             f" multiple of T={self.T}")
        if self.pld_p_fa is not None and not 0.0 < self.pld_p_fa < 0.5:
            raise ValueError(f"LoopConfig.pld_p_fa={self.pld_p_fa}: must be in (0, 0.5)")
        for name, table in (("dll_disc", _DLL_KINDS), ("pll_disc", _PLL_KINDS),
                            ("code_aiding", _CODE_AID), ("cn0_estimator", _CN0_EST), ("pld_kind", _PLD_KINDS)):
            if getattr(self, name) not in table:
                raise ValueError(f"LoopConfig.{name}={getattr(self, name)!r}: one of {list(table)}")
        if self.pll_order == 0 and self.fll_order == 0:
            raise ValueError("LoopConfig: need a PLL or an FLL")
        if self.carrier_loop not in ("closed", "open"):
            raise ValueError(f"LoopConfig.carrier_loop={self.carrier_loop!r}: one of ['closed', 'open']")
        if self.carrier_loop == "open" and not self.carrier_aiding:
            raise ValueError("LoopConfig: carrier_loop='open' needs carrier_aiding=True (the NCO follows the aiding)")
        if self.cn0_estimator == "nwpr" and self.m_blk < 2:
            raise ValueError("LoopConfig: NWPR C/N0 estimator needs T < 20 ms; use 'moments'")

    @property
    def m_blk(self) -> int:
        """Prompts per 20-ms block."""
        return int(round(0.02 / self.T))

    @property
    def n_out(self) -> int:
        """Intervals per output epoch."""
        return int(round(1.0 / (self.output_rate_hz * self.T)))

    @property
    def kc_blk(self) -> int:
        """Blocks per C/N0 estimate."""
        return max(1, int(round(self.cn0_window_s / 0.02)))

    @property
    def pll_coeffs(self) -> tuple[float, float, float]:
        return pll_gains(self.pll_order, self.pll_bn_hz)

    @property
    def fll_coeffs(self) -> tuple[float, float]:
        return fll_gains(self.fll_order, self.fll_bn_hz)

    @property
    def dll_coeffs(self) -> tuple[float, float]:
        return dll_gains(self.dll_order, self.dll_bn_hz)

    @property
    def bw_chips(self) -> float | None:
        """Two-sided front-end bandwidth in chip-rate units (None: ideal code)."""
        return None if self.frontend_bw_hz is None else self.frontend_bw_hz / self.chip_rate

    @property
    def wavelength_m(self) -> float:
        return C_LIGHT / self.carrier_hz

    @property
    def chip_m(self) -> float:
        return C_LIGHT / self.chip_rate


@dataclass
class SignalTruth:
    """True signal parameters per interval, each (K, nch); see the module docstring."""

    tau_chips: np.ndarray
    phase_cyc: np.ndarray
    doppler_hz: np.ndarray
    cn0_dbhz: np.ndarray
    bit: np.ndarray

    def __post_init__(self):
        shp = np.shape(self.tau_chips)
        if len(shp) == 1:
            shp = (shp[0], 1)
        for name in ("tau_chips", "phase_cyc", "doppler_hz", "cn0_dbhz", "bit"):
            a = np.asarray(getattr(self, name), dtype=np.float64)
            a = np.broadcast_to(a.reshape(a.shape[0], -1) if a.ndim == 1 else a, shp)
            setattr(self, name, np.ascontiguousarray(a))

    @property
    def shape(self) -> tuple[int, int]:
        return self.tau_chips.shape


@dataclass
class Aiding:
    """Aiding from the navigation solution per interval, each (K, nch); module docstring."""

    doppler_hz: np.ndarray
    doppler_rate_hz_s: np.ndarray
    code_doppler_chips_s: np.ndarray
    tau_chips: np.ndarray

    def __post_init__(self):
        shp = np.shape(self.doppler_hz)
        if len(shp) == 1:
            shp = (shp[0], 1)
        for name in ("doppler_hz", "doppler_rate_hz_s", "code_doppler_chips_s", "tau_chips"):
            a = np.asarray(getattr(self, name), dtype=np.float64)
            a = np.broadcast_to(a.reshape(a.shape[0], -1) if a.ndim == 1 else a, shp)
            setattr(self, name, np.ascontiguousarray(a))


def truth_from_range(rho_edges_m, cn0_dbhz, T: float, bit=1.0,
                     carrier_hz: float = F_L1, chip_rate: float = CA_CHIP_RATE) -> SignalTruth:
    """Build :class:`SignalTruth` from the line-of-sight range at interval edges.

    ``rho_edges_m``: range (or pseudorange) at t = k T, k = 0..K, shape (K+1,) or (K+1, nch).
    ``cn0_dbhz`` and ``bit`` broadcast against (K, nch) (a (nch,) array is per channel);
    for a single channel given as 1-D range, 1-D inputs are time series (K,).
    Mid-interval values use the edge mean (error rho'' T^2 / 8); the Doppler is the exact
    interval mean -(rho_{k+1} - rho_k) / (lambda T).
    """
    r = np.asarray(rho_edges_m, dtype=np.float64)
    single = r.ndim == 1
    if single:
        r = r[:, None]
    lam = C_LIGHT / carrier_hz
    lc = C_LIGHT / chip_rate
    mid = 0.5 * (r[1:] + r[:-1])
    K, nch = mid.shape

    def _b(x):   # single channel: 1-D = time series; else numpy broadcasting (channel last)
        x = np.asarray(x, dtype=float)
        if single and x.ndim == 1:
            x = x[:, None]
        return np.broadcast_to(x, (K, nch))

    cn0, b = _b(cn0_dbhz), _b(bit)
    return SignalTruth(mid / lc, -mid / lam, -(r[1:] - r[:-1]) / (lam * T), cn0, b)


def aiding_from_range(rho_edges_m, rhodot_m_s, rhoddot_m_s2, T: float,
                      carrier_hz: float = F_L1, chip_rate: float = CA_CHIP_RATE) -> Aiding:
    """Build :class:`Aiding` from predicted range (edges, (K+1, nch)), range rate and
    range acceleration at the interval starts ((K, nch)): f = -rhodot/lambda,
    fdot = -rhoddot/lambda, code Doppler = -rhodot / chip length."""
    r = np.asarray(rho_edges_m, dtype=np.float64)
    v = np.asarray(rhodot_m_s, dtype=np.float64)
    a = np.asarray(rhoddot_m_s2, dtype=np.float64)
    if r.ndim == 1:
        r, v, a = r[:, None], v[:, None], a[:, None]
    lam = C_LIGHT / carrier_hz
    lc = C_LIGHT / chip_rate
    mid = 0.5 * (r[1:] + r[:-1])
    return Aiding(-v / lam, -a / lam, -v / lc, mid / lc)


def _as_configs(configs, nch: int) -> list[LoopConfig]:
    if isinstance(configs, LoopConfig):
        return [configs] * nch
    cl = list(configs)
    if len(cl) != nch:
        raise ValueError(f"got {len(cl)} LoopConfig for {nch} channels")
    if len({c.T for c in cl}) != 1 or len({c.n_out for c in cl}) != 1:
        raise ValueError("all channels of one run must share T and output_rate_hz")
    return cl


def dll_gain_constant(config: LoopConfig) -> float:
    """Gain k making the configured DLL discriminator unit-slope at eps = 0.

    With R the (ideal or band-limited) correlation, R0 = R(0), r = R(d/2), r' = R'(d/2):
    'emlp_norm'  k (|L|^2-|E|^2)/(|L|^2+|E|^2),  k = -r / (2 r')          (ideal: (2-d)/4)
    'emlp_power' k (|L|^2-|E|^2) / A2_hat,      k = -R0^2 / (4 r r')      (ideal: 1/(4(1-d/2)))
    'dot'        k Re{(L-E) P*} / A2_hat,       k = -R0 / (2 r')          (ideal: 1/2)
    where A2_hat estimates the prompt signal power A^2 R0 (unit-noise units).
    """
    d = config.spacing_chips
    if config.bw_chips is None:
        r0, r, rp = 1.0, 1.0 - 0.5 * d, -1.0
    else:
        r0, r = bandlimited_autocorrelation(np.array([0.0, 0.5 * d]), config.bw_chips)
        rp = float(bandlimited_autocorrelation_slope(0.5 * d, config.bw_chips))
    if config.dll_disc == "emlp_norm":
        return -r / (2.0 * rp)
    if config.dll_disc == "emlp_power":
        return -r0 * r0 / (4.0 * r * rp)
    return -r0 / (2.0 * rp)


_TABLE_CACHE: dict = {}


def _corr_table(bw_chips: float):
    key = round(bw_chips, 12)
    if key not in _TABLE_CACHE:
        _TABLE_CACHE[key] = correlation_table(bw_chips)
    return _TABLE_CACHE[key]


def pack_params(configs: Sequence[LoopConfig]) -> tuple[np.ndarray, np.ndarray]:
    """Pack configs into the kernel's (nch, NP) parameter array and (nch, NT) R table."""
    P = np.zeros((len(configs), kn.NP))
    tabs = [None] * len(configs)
    for i, c in enumerate(configs):
        c1p, c2p, c3p = c.pll_coeffs
        c2f, c3f = c.fll_coeffs
        d1, d2 = c.dll_coeffs
        L = epl_noise_cholesky(c.spacing_chips, c.bw_chips)
        P[i, kn.P_KDLL] = dll_gain_constant(c)
        if c.bw_chips is not None:
            x0, dx, tab = _corr_table(c.bw_chips)
            P[i, kn.P_BL] = 1.0
            P[i, kn.P_RT_X0] = x0
            P[i, kn.P_RT_DX] = dx
            P[i, kn.P_SIGSCALE] = 1.0 / np.sqrt(float(bandlimited_autocorrelation(0.0, c.bw_chips)))
            tabs[i] = tab
        P[i, kn.P_FC] = c.carrier_hz
        P[i, kn.P_RC] = c.chip_rate
        P[i, kn.P_D] = c.spacing_chips
        P[i, [kn.P_C1P, kn.P_C2P, kn.P_C3P]] = (c1p, c2p, c3p)
        P[i, [kn.P_C2F, kn.P_C3F]] = (c2f, c3f)
        P[i, [kn.P_DC1, kn.P_DC2]] = (d1, d2)
        P[i, kn.P_DLL_TYPE] = _DLL_KINDS[c.dll_disc]
        P[i, kn.P_PLL_TYPE] = _PLL_KINDS[c.pll_disc]
        P[i, kn.P_CODE_AID] = _CODE_AID[c.code_aiding]
        P[i, kn.P_CAR_AID] = 1.0 if c.carrier_aiding else 0.0
        P[i, kn.P_PLD_THR] = c.pld_threshold
        P[i, kn.P_PLD_ALPHA] = min(1.0, 0.02 / c.pld_tau_s)
        P[i, kn.P_PLD_KIND] = _PLD_KINDS[c.pld_kind]
        P[i, kn.P_PLD_Z] = 0.0 if c.pld_p_fa is None else float(norm.isf(c.pld_p_fa))
        P[i, kn.P_NLOST] = c.lost_blocks
        P[i, kn.P_REACQ] = 1.0 if c.reacquire else 0.0
        P[i, kn.P_AMP_ALPHA] = min(1.0, c.T / c.amp_tau_s)
        P[i, kn.P_CN0_EST] = _CN0_EST[c.cn0_estimator]
        P[i, [kn.P_L11, kn.P_L21, kn.P_L22, kn.P_L31, kn.P_L32, kn.P_L33]] = (
            L[0, 0], L[1, 0], L[1, 1], L[2, 0], L[2, 1], L[2, 2])
        P[i, kn.P_FLL_ON] = 1.0 if c.fll_order > 0 else 0.0
        P[i, kn.P_KC] = c.kc_blk
        P[i, kn.P_CN0_THR] = c.cn0_lock_threshold_dbhz
        P[i, kn.P_CAR_OPEN] = 1.0 if c.carrier_loop == "open" else 0.0
    nt = max([t.size for t in tabs if t is not None], default=2)
    rtab = np.zeros((len(configs), nt))
    for i, t in enumerate(tabs):
        if t is not None:
            rtab[i, :t.size] = t
    return P, rtab


def init_state(configs, tau0_chips, f0_hz=0.0, phase0_cyc=0.0, cn0_init_dbhz=45.0,
               fdot_hz_s=0.0, t0_s=0.0) -> np.ndarray:
    """Initial (nch, NS) state: code NCO delay ``tau0_chips`` and carrier NCO phase
    ``phase0_cyc`` at channel time ``t0_s``; ``f0_hz`` is the initial NCO frequency of an
    unaided loop, or the initial residual added to the aiding of an aided one;
    ``fdot_hz_s`` the initial frequency-rate integrator (3rd-order unaided loop). Arrays of
    shape (nch,) or scalars."""
    tau0 = np.atleast_1d(np.asarray(tau0_chips, dtype=float))
    nch = tau0.size
    cl = _as_configs(configs, nch)
    f0 = np.broadcast_to(np.asarray(f0_hz, dtype=float), (nch,))
    th0 = np.broadcast_to(np.asarray(phase0_cyc, dtype=float), (nch,))
    cn0 = np.broadcast_to(np.asarray(cn0_init_dbhz, dtype=float), (nch,))
    S = np.zeros((nch, kn.NS))
    S[:, kn.S_TAU] = tau0
    S[:, kn.S_TH] = th0
    S[:, kn.S_TH0] = th0
    S[:, kn.S_FL] = f0
    S[:, kn.S_X2] = f0
    S[:, kn.S_PLD] = 1.0
    S[:, kn.S_LOCK] = 1.0
    S[:, kn.S_CN0] = cn0
    S[:, kn.S_AMP2] = [2.0 * 10.0 ** (0.1 * cn0[i]) * cl[i].T for i in range(nch)]
    S[:, kn.S_X3] = fdot_hz_s
    S[:, kn.S_T] = t0_s
    return S


def init_state_from_truth(configs, truth: SignalTruth, dtau_chips=0.0, dphase_cyc=0.0,
                          dfreq_hz=0.0, cn0_init_dbhz=None, aiding: Aiding | None = None,
                          fdot_hz_s=0.0):
    """Initial state placed on the truth of interval 0 plus given errors (replica - truth).

    Back-propagates the mid-interval truth to t = 0: tau0 = tau_mid + (f_D R_c/f_c) T/2,
    phase0 = phase_mid - f_D T/2. With carrier aiding (``aiding`` given) the loop residual
    starts at f_D - f_aid + dfreq_hz, otherwise the NCO frequency starts at f_D + dfreq_hz
    and its rate integrator at ``fdot_hz_s`` (Hz/s). An unaided DLL (code_aiding 'none')
    starts with the true delay rate -f_D R_c / f_c in its integrator. An open carrier loop
    (``carrier_loop='open'``) has no loop state: its NCO is the aiding alone.
    """
    K, nch = truth.shape
    cl = _as_configs(configs, nch)
    T = cl[0].T
    fd = truth.doppler_hz[0]
    rc = np.array([c.chip_rate for c in cl])
    fc = np.array([c.carrier_hz for c in cl])
    tau0 = truth.tau_chips[0] + fd * rc / fc * 0.5 * T + dtau_chips
    th0 = truth.phase_cyc[0] - 0.5 * fd * T + dphase_cyc
    f0 = fd + dfreq_hz
    if aiding is not None and cl[0].carrier_aiding:
        f0 = f0 - aiding.doppler_hz[0]
    cn0 = truth.cn0_dbhz[0] if cn0_init_dbhz is None else cn0_init_dbhz
    S = init_state(cl, tau0, f0, th0, cn0)
    for i, c in enumerate(cl):
        if not c.carrier_aiding:
            S[i, kn.S_X3] = np.broadcast_to(fdot_hz_s, (nch,))[i]
        if c.code_aiding == "none":
            S[i, kn.S_XC] = S[i, kn.S_VC] = -fd[i] * rc[i] / fc[i]
        if c.carrier_loop == "open":          # no loop filter: the NCO is the aiding alone
            S[i, kn.S_FL] = S[i, kn.S_X2] = 0.0
    return S


@dataclass
class TrackingOutput:
    """Measurements per output epoch, each (Kout, nch) (``t``: (Kout,), s, window end)."""

    t: np.ndarray
    pr_m: np.ndarray
    prr_m_s: np.ndarray
    cn0_dbhz: np.ndarray
    lock: np.ndarray
    code_disc_chips: np.ndarray
    phase_disc_cyc: np.ndarray
    pr_sigma_m: np.ndarray
    prr_sigma_m_s: np.ndarray
    diag: dict = field(default_factory=dict)   # per-interval (K, nch) arrays if requested
    freq_disc_hz: np.ndarray | None = None     # mean FLL-discriminator output (open carrier loop)


_DIAG_NAMES = {"dphi_cyc": kn.G_DPHI, "eps_chips": kn.G_EPS, "df_hz": kn.G_DF, "IP": kn.G_IP,
               "QP": kn.G_QP, "pld": kn.G_PLD, "ep_cyc": kn.G_EP, "ec_chips": kn.G_EC,
               "fnco_hz": kn.G_FNCO}


def measurement_sigmas(config: LoopConfig, cn0_dbhz):
    """Theoretical 1-sigma of the pseudorange (m) and pseudorange rate (m/s) outputs.

    sigma_rho = chip_m sqrt(sigma_n,DLL^2 sum r_k^2), sigma_rhodot = lambda/W
    sqrt(sigma_n,PLL^2 G_W), with sigma_n^2 the per-interval discriminator variances at
    ``cn0_dbhz`` and r_k, G_W the exact noise gains of the discrete loops
    (:func:`theory.closed_loop_impulse`, :func:`theory.window_increment_gain`).
    For the pure FLL the rate sigma is not modelled (NaN).
    """
    c = config
    cn0 = np.maximum(np.asarray(cn0_dbhz, dtype=float), 10.0)
    d1, d2 = c.dll_coeffs
    _, r, _ = theory.closed_loop_impulse(d1, d2, 0.0, c.T)
    kind = "dot" if c.dll_disc == "dot" else "emlp"
    pr = c.chip_m * np.sqrt(theory.dll_disc_var_chips2(cn0, c.T, c.spacing_chips, kind,
                                                        c.bw_chips) * np.sum(r * r))
    if c.carrier_loop == "open":
        return pr, c.wavelength_m * vfll_freq_sigma_hz(c, cn0)
    if c.pll_order == 0:
        return pr, np.full_like(pr, np.nan)
    g = theory.window_increment_gain(*c.pll_coeffs, c.T, c.n_out)
    prr = c.wavelength_m / (c.n_out * c.T) * np.sqrt(theory.pll_disc_var_cyc2(cn0, c.T) * g)
    return pr, prr


def vfll_freq_sigma_hz(config: LoopConfig, cn0_dbhz):
    """1-sigma (Hz) of the open-loop frequency measurement ``f_NCO + mean(e_f)`` over one
    output window W = n T (vector FLL). The mean of the n cross/dot discriminator outputs
    of the window telescopes to ``(phi_n - phi_0) / (2 pi W)`` (phi the prompt phase), so
    ``sigma_f = sqrt(2 sigma_phi^2) / (2 pi W)`` with the prompt-phase variance
    ``sigma_phi^2 = (1 + 1/(2 T C/N0)) / (2 T C/N0)`` rad^2 (thermal noise, Costas squaring
    loss). Successive windows share an end point: their errors have correlation -1/2."""
    c = config
    x = c.T * 10.0 ** (0.1 * np.maximum(np.asarray(cn0_dbhz, dtype=float), 10.0))
    var_phi = (1.0 + 1.0 / (2.0 * x)) / (2.0 * x)
    return np.sqrt(2.0 * var_phi) / (2.0 * np.pi * c.n_out * c.T)


def _zeros_aiding(K: int, nch: int) -> Aiding:
    z = np.zeros((K, nch))
    return Aiding(z, z, z, z)


def run_channels(truth: SignalTruth, state: np.ndarray, configs, rng: np.random.Generator,
                 aiding: Aiding | None = None, diagnostics: bool = False,
                 noise_scale: float = 1.0) -> TrackingOutput:
    """Run the compiled kernel over all intervals of ``truth``; ``state`` is updated in place
    (call again with the next chunk to continue, e.g. with fresh aiding from the filter).

    ``configs``: one :class:`LoopConfig` or one per channel (same T and output rate).
    ``noise_scale`` = 0 gives the noise-free loop (dynamic-error studies).
    """
    K, nch = truth.shape
    cl = _as_configs(configs, nch)
    c0 = cl[0]
    if state.shape != (nch, kn.NS):
        raise ValueError(f"state has shape {state.shape}, expected {(nch, kn.NS)}")
    ad = aiding if aiding is not None else _zeros_aiding(K, nch)
    if ad.doppler_hz.shape != (K, nch):
        raise ValueError(f"aiding shape {ad.doppler_hz.shape} != truth shape {(K, nch)}")
    if any(c.carrier_aiding for c in cl) and aiding is None:
        raise ValueError("carrier_aiding=True but no Aiding given")
    P, rtab = pack_params(cl)
    out = np.full((K // c0.n_out + 2, nch, kn.NO), np.nan)
    diag = np.zeros((K if diagnostics else 0, nch, kn.NG))
    nrow = kn.run_kernel(c0.T, float(noise_scale), c0.n_out, c0.m_blk,
                         truth.tau_chips, truth.phase_cyc, truth.doppler_hz, truth.cn0_dbhz,
                         truth.bit, ad.doppler_hz, ad.doppler_rate_hz_s, ad.code_doppler_chips_s,
                         ad.tau_chips, P, state, rng, out, diag, rtab, kn.NO_EXT)
    return _make_output(out[:nrow], diag if diagnostics else None, cl)


def _make_output(out: np.ndarray, diag, cl) -> TrackingOutput:
    pr_sig = np.empty(out.shape[:2])
    prr_sig = np.empty(out.shape[:2])
    for i, c in enumerate(cl):
        pr_sig[:, i], prr_sig[:, i] = measurement_sigmas(c, out[:, i, kn.O_CN0])
    dd = {}
    if diag is not None:
        dd = {name: diag[:, :, j] for name, j in _DIAG_NAMES.items()}
    return TrackingOutput(
        t=out[:, 0, kn.O_T] if out.shape[0] else np.zeros(0),
        pr_m=out[:, :, kn.O_PR], prr_m_s=out[:, :, kn.O_PRR], cn0_dbhz=out[:, :, kn.O_CN0],
        lock=out[:, :, kn.O_LOCK], code_disc_chips=out[:, :, kn.O_ECODE],
        phase_disc_cyc=out[:, :, kn.O_EPH], pr_sigma_m=pr_sig, prr_sigma_m_s=prr_sig, diag=dd,
        freq_disc_hz=out[:, :, kn.O_EFREQ])


class ChannelBank:
    """Stateful set of channels for chunked runs (the deep-coupling engine's handle).

    Holds the configs, the packed state and the random generator; each :meth:`run` call
    advances all channels over the given truth/aiding chunk and returns its measurements.
    """

    def __init__(self, configs, state: np.ndarray, rng: np.random.Generator):
        self.configs = _as_configs(configs, state.shape[0])
        self.state = state
        self.rng = rng

    def run(self, truth: SignalTruth, aiding: Aiding | None = None,
            diagnostics: bool = False) -> TrackingOutput:
        return run_channels(truth, self.state, self.configs, self.rng, aiding, diagnostics)

    @property
    def lock(self) -> np.ndarray:
        """(nch,) current lock flags."""
        return self.state[:, kn.S_LOCK] > 0.5

    @property
    def cn0_dbhz(self) -> np.ndarray:
        """(nch,) latest C/N0 estimates, dB-Hz."""
        return self.state[:, kn.S_CN0].copy()

    @property
    def n_reacquisitions(self) -> np.ndarray:
        """(nch,) re-initialisations from aiding so far."""
        return self.state[:, kn.S_NREACQ].astype(int)

    @property
    def code_delay_chips(self) -> np.ndarray:
        """(nch,) code-NCO delay at the current time, chips."""
        return self.state[:, kn.S_TAU].copy()

    @property
    def carrier_phase_cyc(self) -> np.ndarray:
        """(nch,) carrier-NCO phase at the current time, cycles."""
        return self.state[:, kn.S_TH].copy()
