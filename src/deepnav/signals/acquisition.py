"""FFT acquisition: parallel code-phase search, coherent + non-coherent integration.

Signal model (real IF or complex baseband samples x[n] at rate fs, t_n = n / fs):

    x[n] = sqrt(2C) D(t) c(p(t_n)) cos(2 pi (f_IF + f_D) t_n + phi) + w[n]       (real)

with ``p(t)`` the received code phase in chips (chip index of the code arriving at t;
``p(t) = p_0 + R_c (1 + f_D / f_carrier) t``), D the data bit. For each Doppler bin f_D
(step ``doppler_step_hz``) and each block k of M code periods (coherent time
T_c = M ms, N = round(fs T_c) samples), the circular correlation over all code delays m

    Y_k[m] = sum_n x[kN + n] exp(-j 2 pi (f_IF + f_D) t_{kN+n}) c_rep[n - m]

is one FFT / IFFT pair (``c_rep`` = M periods of the code sampled at fs). The
non-coherent statistic over K blocks, with the per-block code drift
(code Doppler and a non-integer number of samples per code period) removed by
shifting block k by its expected delay change, is

    S[f_D, m] = sum_k |Y_k[m + delta_k]|^2 / sigma_Y^2,     sigma_Y^2 = E|Y|^2 (noise)

sigma_Y^2 is estimated as the grid mean of |Y|^2 (signal energy sits in a handful
of the ~10^5-10^6 cells). Under noise alone 2 S ~ chi^2(2K). The threshold for a
false-alarm probability ``p_fa`` over the whole search of one PRN (N_cells = bins x N
cells, treated as independent -- conservative, since neighbouring delay cells of an
oversampled correlation are correlated) is

    alpha = 1 - (1 - p_fa)^(1/N_cells),     S_thr = chi2.isf(alpha, 2K) / 2.

With signal, E[S] = K (1 + C/N0 T_c) at the true cell (unit-noise convention of
:mod:`deepnav.tracking.correlator`: coherent SNR = C/N0 T_c), so the peak gives

    C/N0_hat = (S_peak / K - 1) / T_c       [reported in dB-Hz]

(biased low by the Doppler-bin scallop (sinc(df T_c)^2), the delay-cell offset,
quantisation and front-end filtering: it is the *effective* C/N0 of the recording).

Aided search (``code_center_chips``, ``code_halfwidth_chips``, ``doppler_center_hz``,
``doppler_max_hz``): only the cells inside the window count, for the peak and for
N_cells; the smaller N_cells lowers the threshold at the same p_fa (see
:mod:`deepnav.signals.reacquisition` for windows from a predicted covariance).

Outputs per PRN: ``doppler_hz`` (refined, see :func:`refine_doppler`), the code phase
``code_phase_chips`` = p_0, the chip index of the received code at the first sample
(in [0, code length)), refined to a fraction of a sample by a parabola through the
three delay cells around the peak, ``cn0_dbhz``, ``metric`` = S_peak, ``threshold``,
``detected`` = S_peak > threshold.

Doppler sign: f_D > 0 for an approaching satellite (received frequency above f_IF);
for a spectrally inverted front end (``Recording.inverted``) the carrier appears at
f_IF - f_D (and its phase with the opposite sign), and the search mixes there.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.fft as sfft
from scipy.stats import chi2

from deepnav.constants import B1I_CHIP_RATE, CA_CHIP_RATE, F_B1I, F_L1
from deepnav.signals.frontend import Recording
from deepnav.tracking.codes import bds_b1i_code, gps_ca_code

__all__ = ["Signal", "GPS_CA", "BDS_B1I", "AcqConfig", "AcqResult", "acquire", "detection_threshold",
           "sampled_code", "refine_doppler", "decimation_factor", "to_baseband", "prompt_series"]


@dataclass(frozen=True)
class Signal:
    """A spreading code family: carrier (Hz), chip rate (chip/s), code length, generator."""

    name: str
    carrier_hz: float
    chip_rate: float
    code_len: int
    prns: tuple[int, ...]

    def code(self, prn: int) -> np.ndarray:
        """Chips (+/-1, int8) of ``prn``."""
        return gps_ca_code(prn) if self.name == "gps_ca" else bds_b1i_code(prn)

    @property
    def period_s(self) -> float:
        return self.code_len / self.chip_rate

    def sat_id(self, prn: int) -> str:
        return f"{'G' if self.name == 'gps_ca' else 'C'}{prn:02d}"


GPS_CA = Signal("gps_ca", F_L1, CA_CHIP_RATE, 1023, tuple(range(1, 33)))
BDS_B1I = Signal("bds_b1i", F_B1I, B1I_CHIP_RATE, 2046, tuple(range(1, 38)))


@dataclass(frozen=True)
class AcqConfig:
    """Search parameters: coherent time ``coherent_ms`` (whole code periods), number of
    non-coherent blocks, Doppler half-range and step (Hz), total false-alarm probability
    per PRN search, and the PRNs (None: all of the signal)."""

    coherent_ms: int = 1
    noncoherent: int = 10
    doppler_max_hz: float = 7000.0
    doppler_step_hz: float = 250.0
    doppler_center_hz: float = 0.0
    p_fa: float = 1e-3
    prns: tuple[int, ...] | None = None
    signal: Signal = GPS_CA
    start_s: float = 0.0
    code_center_chips: float | None = None     # aided search: code-phase window centre (chips at
    code_halfwidth_chips: float = 1023.0       # sample 0) and half-width; None: the full period
    decimate: int | None = 1                   # search on baseband decimated by D; None: auto

    def __post_init__(self):
        if self.coherent_ms < 1 or self.noncoherent < 1:
            raise ValueError("AcqConfig: coherent_ms and noncoherent must be >= 1")
        if not 0.0 < self.p_fa < 1.0:
            raise ValueError(f"AcqConfig: p_fa must be in (0, 1), got {self.p_fa}")
        if self.doppler_step_hz <= 0.0 or self.doppler_max_hz < 0.0:
            raise ValueError("AcqConfig: doppler_step_hz > 0 and doppler_max_hz >= 0 required")


@dataclass
class AcqResult:
    """One row per searched PRN (arrays (n,)) plus the search description."""

    prn: np.ndarray
    doppler_hz: np.ndarray
    code_phase_chips: np.ndarray
    cn0_dbhz: np.ndarray
    metric: np.ndarray
    threshold: np.ndarray
    detected: np.ndarray
    doppler_coarse_hz: np.ndarray
    config: AcqConfig
    fs: float
    info: dict = field(default_factory=dict)

    def rows(self):
        for i in range(self.prn.size):
            yield dict(prn=int(self.prn[i]), doppler_hz=float(self.doppler_hz[i]),
                       code_phase_chips=float(self.code_phase_chips[i]), cn0_dbhz=float(self.cn0_dbhz[i]),
                       metric=float(self.metric[i]), detected=bool(self.detected[i]),
                       threshold=float(self.threshold[i]))


def detection_threshold(p_fa: float, n_noncoh: int, n_cells: int) -> float:
    """Threshold on S (module docstring) for total false-alarm probability ``p_fa`` over
    ``n_cells`` independent cells with ``n_noncoh`` non-coherent blocks."""
    alpha = -np.expm1(np.log1p(-p_fa) / n_cells)
    return float(chi2.isf(alpha, 2 * n_noncoh) / 2.0)


def sampled_code(sig: Signal, prn: int, fs: float, n: int, phase0_chips: float = 0.0,
                 code_rate: float | None = None) -> np.ndarray:
    """Code chips at samples n = 0..n-1: c[floor(phase0 + rate n / fs) mod L], float32."""
    rate = sig.chip_rate if code_rate is None else code_rate
    idx = np.floor(phase0_chips + rate * np.arange(n) / fs).astype(np.int64) % sig.code_len
    return sig.code(prn).astype(np.float32)[idx]


def carrier_in_samples(rec: Recording, doppler_hz: float) -> float:
    """Frequency (Hz) at which a carrier of Doppler f_D appears in the samples:
    f_IF + f_D, or f_IF - f_D for a spectrally inverted front end."""
    return rec.fif - doppler_hz if rec.inverted else rec.fif + doppler_hz


def _mix(x: np.ndarray, f: float, fs: float, n0: int) -> np.ndarray:
    """x exp(-j 2 pi f t), t = (n0 + n) / fs."""
    ph = (-2.0 * np.pi * f / fs) * (n0 + np.arange(x.size))
    return x * np.exp(1j * ph).astype(np.complex64)


def decimation_factor(rec: Recording, cfg: AcqConfig) -> int:
    """D for the search: ``cfg.decimate``, or automatically floor(fs / (4 R_c)) (>= 4
    samples a chip after decimation), 1 = none."""
    if cfg.decimate is not None:
        return int(cfg.decimate)
    return max(1, int(np.floor(rec.fs / (4.0 * cfg.signal.chip_rate))))


def to_baseband(rec: Recording, D: int) -> Recording:
    """Complex baseband at fs / D: mix by exp(-j 2 pi f_IF t) (conjugate for an inverted
    front end, so the result is never inverted), low-pass and decimate by D
    (``scipy.signal.resample_poly``, Kaiser FIR, zero group delay: sample n of the result
    is sample n D of the input)."""
    from scipy.signal import resample_poly
    bb = _mix(rec.samples, rec.fif, rec.fs, 0)
    if rec.inverted:
        bb = np.conj(bb)
    y = resample_poly(bb, 1, D).astype(np.complex64)
    return Recording(y, rec.fs / D, 0.0, False, rec.t0_offset_s, rec.source)


def acquire(rec: Recording, cfg: AcqConfig = AcqConfig()) -> AcqResult:
    """Search every PRN of ``cfg`` in ``rec``; see the module docstring.

    With decimation (:func:`decimation_factor` > 1) the search (detection, metric,
    threshold) runs on the decimated baseband; each detected PRN's code phase, C/N0 and
    fine Doppler are then re-measured at the full rate in a +/-2-chip window at its bin.
    Off by default: on the flight recording (fs/5 = 4.096 MHz) it is not faster (the
    filter costs what the smaller FFTs save) and its lower threshold (5x fewer, less
    correlated cells) let one noise peak through at P_fa = 1e-3 (PRN 29, 40 below the
    horizon: S = 40.4 against 39.9; at full rate 40.9 against 41.9)."""
    D = decimation_factor(rec, cfg)
    if D < 2:
        return _acquire_at(rec, cfg)
    res = _acquire_at(to_baseband(rec, D), cfg, refine=False)
    for i in np.flatnonzero(res.detected):
        c1 = AcqConfig(**{**cfg.__dict__, "prns": (int(res.prn[i]),), "doppler_center_hz": float(res.doppler_coarse_hz[i]),
                          "doppler_max_hz": 0.0, "code_center_chips": float(res.code_phase_chips[i]),
                          "code_halfwidth_chips": 2.0, "decimate": 1})
        r1 = _acquire_at(rec, c1)
        res.code_phase_chips[i] = r1.code_phase_chips[0]
        res.cn0_dbhz[i] = r1.cn0_dbhz[0]
        res.doppler_hz[i] = r1.doppler_hz[0]
    res.fs = rec.fs
    res.info["decimation"] = D
    return res


def _acquire_at(rec: Recording, cfg: AcqConfig, refine: bool = True) -> AcqResult:
    sig = cfg.signal
    fs = rec.fs
    M, K = cfg.coherent_ms, cfg.noncoherent
    Tc = M * 1e-3 * (sig.period_s / 1e-3)
    N = int(round(fs * Tc))
    i0 = int(round(cfg.start_s * fs))
    if i0 < 0 or i0 + N * K > rec.samples.size:
        raise ValueError(f"{rec.source}: acquisition needs {N * K} samples from {i0}"
                         f" ({K} x {Tc * 1e3:g} ms), the recording has {rec.samples.size}")
    prns = cfg.prns if cfg.prns is not None else sig.prns
    nb = int(np.floor(cfg.doppler_max_hz / cfg.doppler_step_hz))
    dops = cfg.doppler_center_hz + cfg.doppler_step_hz * np.arange(-nb, nb + 1)
    x = rec.samples[i0: i0 + N * K]
    # replicas: M code periods sampled at fs, FFT conjugated
    creps = np.stack([sfft.fft(sampled_code(sig, p, fs, N).astype(np.complex64)) for p in prns]).conj()
    S = np.zeros((len(prns), dops.size, N), dtype=np.float32)
    samples_per_period = fs * sig.period_s
    for j, fd in enumerate(dops):
        mixed = _mix(x, carrier_in_samples(rec, fd), fs, i0).reshape(K, N)
        X = sfft.fft(mixed, axis=1)
        # expected delay change of block k: code period shrinks by (1 + fd/fc)
        per = samples_per_period / (1.0 + fd / sig.carrier_hz)
        shifts = np.rint(np.arange(K) * (N - M * per)).astype(int)
        for i0p in range(0, len(prns), 8):              # PRNs in batches of 8 (memory)
            Y = sfft.ifft(X[None, :, :] * creps[i0p:i0p + 8, None, :], axis=-1)
            P = Y.real ** 2 + Y.imag ** 2
            if not shifts.any():
                S[i0p:i0p + 8, j] = P.sum(axis=1)
                continue
            for k in range(K):
                # block k sees the code start at m0 - k (N - M per): sample it there
                S[i0p:i0p + 8, j] += np.roll(P[:, k], shifts[k], axis=-1)
    mask = None
    if cfg.code_center_chips is not None and cfg.code_halfwidth_chips < 0.5 * sig.code_len:
        rate_c = sig.chip_rate * (1.0 + cfg.doppler_center_hz / sig.carrier_hz)
        cp_cells = (-(np.arange(N) + i0) * rate_c / fs) % sig.code_len   # code phase (sample 0) of cell m
        dcp = np.mod(cp_cells - cfg.code_center_chips + 0.5 * sig.code_len, sig.code_len) - 0.5 * sig.code_len
        mask = np.abs(dcp) <= cfg.code_halfwidth_chips
        if not mask.any():
            raise ValueError("AcqConfig: the code window holds no delay cell")
    n_cells = dops.size * (N if mask is None else int(mask.sum()))
    thr = detection_threshold(cfg.p_fa, K, n_cells)
    out = {k: np.empty(len(prns)) for k in ("dop", "dopc", "cp", "cn0", "met")}
    for i, p in enumerate(prns):
        S0 = S[i] / (S[i].mean() / K)               # unit noise: E[S] = K under noise
        Si = S0 if mask is None else np.where(mask[None, :], S0, -np.inf)
        j, m = np.unravel_index(int(np.argmax(Si)), Si.shape)
        peak = float(Si[j, m])
        a, b, c = float(S0[j, (m - 1) % N]), peak, float(S0[j, (m + 1) % N])
        den = a - 2.0 * b + c
        dm = 0.5 * (a - c) / den if den < 0.0 else 0.0
        dm = float(np.clip(dm, -0.5, 0.5))
        n0 = m + dm                                  # code start (chip 0) at sample n0 of block 0
        rate = sig.chip_rate * (1.0 + dops[j] / sig.carrier_hz)
        out["cp"][i] = (-(n0 + i0) * rate / fs) % sig.code_len   # chip index at sample 0
        out["dopc"][i] = dops[j]
        out["dop"][i] = dops[j]
        out["met"][i] = peak
        snr = peak / K - 1.0
        out["cn0"][i] = 10.0 * np.log10(snr / Tc) if snr > 0.0 else np.nan
    det = out["met"] > thr
    res = AcqResult(np.array(prns), out["dop"], out["cp"], out["cn0"], out["met"],
                    np.full(len(prns), thr), det, out["dopc"], cfg, fs,
                    info=dict(n_cells=n_cells, n_dopplers=int(dops.size), samples_per_block=N))
    for i in np.flatnonzero(det) if refine else ():
        res.doppler_hz[i] = refine_doppler(rec, sig, int(prns[i]), res.code_phase_chips[i],
                                           res.doppler_coarse_hz[i], cfg.doppler_step_hz, i0)
    return res


def prompt_series(rec: Recording, sig: Signal, prn: int, code_phase_chips: float, doppler_hz: float,
                  i0: int = 0, n_periods: int | None = None) -> np.ndarray:
    """Open-loop 1-code-period prompts z_k (complex, (n_periods,)) at fixed Doppler and the
    code phase propagated with the code Doppler; block k starts at sample i0 + round(k P)."""
    fs = rec.fs
    rate = sig.chip_rate * (1.0 + doppler_hz / sig.carrier_hz)
    per = sig.code_len / rate * fs
    n_max = int((rec.samples.size - i0) / per) - 1
    n_periods = n_max if n_periods is None else min(n_periods, n_max)
    n = int(np.floor(per))
    # code phase at sample i0 = code_phase + rate i0/fs; next code start at that sample offset
    p_i0 = (code_phase_chips + rate * i0 / fs) % sig.code_len
    first = i0 + (sig.code_len - p_i0) / rate * fs          # sample of the next chip-0 boundary
    starts = np.rint(first + per * np.arange(n_periods)).astype(np.int64)
    keep = starts + n <= rec.samples.size
    starts = starts[keep]
    code = sampled_code(sig, prn, fs, n, 0.0, rate)
    idx = starts[:, None] + np.arange(n)[None, :]
    lo = np.exp((-2j * np.pi * carrier_in_samples(rec, doppler_hz) / fs) * idx)
    seg = rec.samples[idx] * lo.astype(np.complex64)
    return seg @ code.astype(np.complex64)


def refine_doppler(rec: Recording, sig: Signal, prn: int, code_phase_chips: float, coarse_hz: float,
                   step_hz: float, i0: int = 0) -> float:
    """Fine Doppler from the squared prompts (data bits removed): the periodogram of
    z_k^2 (1 code period apart) peaks at 2 (f_D - coarse); searched over |f_D - coarse| <=
    min(step, 1/(4 P)) on a 0.25-Hz grid (P the code period). Returns Hz."""
    z = prompt_series(rec, sig, prn, code_phase_chips, coarse_hz, i0)
    if z.size < 4:
        return float(coarse_hz)
    z2 = z * z
    t = sig.period_s * np.arange(z.size)
    lim = min(step_hz, 0.25 / sig.period_s)
    grid = np.arange(-lim, lim + 0.25, 0.25)
    spec = np.abs(np.exp(-2j * np.pi * 2.0 * np.outer(grid, t)) @ z2)
    sign = -1.0 if rec.inverted else 1.0              # inverted: the prompt phase turns backwards
    return float(coarse_hz + sign * grid[int(np.argmax(spec))])
