"""Signal-presence (code-lock) detector designed for a stated false-alarm probability.

Statistic: the prompt power over a window of ``N = window_s / T`` coherent intervals,
noise normalised to unit variance per component (the kernel's correlator model,
:mod:`deepnav.tracking.correlator`): ``P_k = A_k e^{i phi_k} + w_k``,
``|A_k|^2 = 2 (C/N0) T`` (ideal code alignment, no frequency error), ``w_k ~ CN(0, 2)``.
The noise floor is known (a receiver measures it on a noise channel), so

    C/N0_hat = (mean_k |P_k|^2 - 2) / (2 T)                                    [Hz]

(``LoopConfig(cn0_estimator='power')``), independent of the carrier phase and of the
data bits, i.e. a non-coherent accumulation of N coherent intervals. Distributions of
``Z = sum_k |P_k|^2``:

* H0 (no signal): ``Z ~ chi^2_{2N}`` (central);
* H1 (signal at C/N0): ``Z ~ chi'^2_{2N}(lambda)``, non-centrality ``lambda = 2 N (C/N0) T``.

The detector declares "signal present / locked" when ``C/N0_hat >= thr``, i.e.
``Z >= N (2 + 2 T 10^(thr/10))``. Designed for a false-alarm probability ``p_fa`` per
decision (one decision per window, so a false-alarm rate ``p_fa / window_s`` per second
on a channel with no signal):

    thr = 10 log10((chi2.isf(p_fa, 2N) / N - 2) / (2 T))                      [dB-Hz]

and its probability of declaring loss on a present signal (missed detection) per decision
is ``ncx2.cdf(N (2 + 2 T 10^(thr/10)), 2N, lambda)``. Longer coherent intervals at the
same window lower the threshold (fewer, stronger non-coherent terms): for p_fa = 1e-3 and
a 1-s window, 20.0 dB-Hz at T = 1 ms, 15.3 at 10 ms, 13.9 at 20 ms.

Phase-lock indicator (PLI) designed for a false-alarm probability
-----------------------------------------------------------------
The tracking kernel forms one indicator per 20-ms block of m prompts (block sum
``z = sum_k P_k = m A e^{i dphi} + w``, ``w ~ CN(0, 2 m)`` in the unit-noise scale, block
coherent SNR ``rho = |m A|^2 / E|w|^2 = m A^2 / 2 = (C/N0) 0.02 s``) and smooths it with a
first-order filter of gain ``alpha = min(1, 0.02 / tau)`` per block
(:mod:`deepnav.tracking.channel`). Indicators (``pld_kind``): ``ratio`` NBD/NBP
= Re(z^2)/|z|^2; ``costas_norm`` Re(z^2) / (m A)^2 (estimates cos 2 dphi); ``pilot_norm``
Re(z) / (m A) (estimates cos dphi, bits known).

H0 = carrier out of lock: dphi uniform on the circle, signal still present (the
dangerous case: a loop slipping or run away in frequency, its power detector still
satisfied). Then every indicator has mean 0 and per-block variance

* ``ratio``: ``v0 = E cos^2 2 theta = 1/2`` exactly, at any C/N0 (z's phase is uniform);
* ``costas_norm``: ``v0 = E|z|^4 / (2 S^2) = 1/2 + 2/rho + 1/rho^2``
  (``E|z|^4 = S^2 + 4 S s2 + 2 s2^2``, S = |m A|^2, s2 = E|w|^2);
* ``pilot_norm``: ``v0 = (S/2 + s2/2) / S = 1/2 + 1/(2 rho)``.

Successive blocks are independent under H0, so the smoothed indicator has variance
``v0 alpha / (2 - alpha)`` (Gaussian by the central limit theorem over the
``(2 - alpha)/alpha`` blocks it averages). The threshold for a false-alarm probability
``p_blk`` per block decision ("in lock" declared on an out-of-lock carrier) is

    thr = z(p_blk) sqrt(v0 alpha / (2 - alpha)),    z = Phi^-1(1 - p_blk).

The kernel evaluates it every block with rho from its running power estimate (the
normalised kinds; the ratio's threshold is constant). The deep loop states the rate per
second: ``p_blk = p_fa * 0.02`` gives at most ``p_fa`` false alarms per second by the union
bound over a second's 50 block decisions (:mod:`deepnav.deep.config`). Example: p_fa =
1e-3/s, tau = 1 s: ratio 0.29; costas_norm at 24 dB-Hz (rho = 5) 0.40; pilot_norm at
14 dB-Hz (rho = 0.5) 0.51 (tau = 2 s: 0.36).
"""
from __future__ import annotations

import math

import numpy as np
from scipy import stats

__all__ = ["pld_h0_variance", "pld_threshold", "power_detector_pfa", "power_detector_pmiss",
           "power_detector_threshold_dbhz", "power_detector_window_s"]


def _n(T: float, window_s: float) -> int:
    n = int(round(window_s / T))
    if n < 1 or not (T > 0 and np.isfinite(T)):
        raise ValueError(f"detector window {window_s} s must hold at least one interval T = {T} s")
    return n


def power_detector_threshold_dbhz(T: float, window_s: float, p_fa: float) -> float:
    """C/N0 threshold (dB-Hz) of the power detector for false-alarm probability ``p_fa``
    per decision (module doc)."""
    if not 0.0 < p_fa < 1.0:
        raise ValueError(f"p_fa={p_fa}: must be in (0, 1)")
    N = _n(T, window_s)
    x = stats.chi2.isf(p_fa, 2 * N) / N - 2.0
    return float(10.0 * np.log10(x / (2.0 * T))) if x > 0 else float("-inf")


def power_detector_pfa(T: float, window_s: float, thr_dbhz: float) -> float:
    """False-alarm probability per decision at threshold ``thr_dbhz`` (inverse of
    :func:`power_detector_threshold_dbhz`)."""
    N = _n(T, window_s)
    return float(stats.chi2.sf(N * (2.0 + 2.0 * T * 10.0 ** (0.1 * thr_dbhz)), 2 * N))


def power_detector_pmiss(T: float, window_s: float, thr_dbhz: float, cn0_dbhz) -> np.ndarray:
    """Probability per decision that the detector declares loss on a signal at ``cn0_dbhz``
    (perfect code and carrier-frequency alignment; misalignment lowers the power)."""
    N = _n(T, window_s)
    lam = 2.0 * N * T * 10.0 ** (0.1 * np.asarray(cn0_dbhz, float))
    return stats.ncx2.cdf(N * (2.0 + 2.0 * T * 10.0 ** (0.1 * thr_dbhz)), 2 * N, lam)


PLD_KINDS = ("ratio", "costas_norm", "pilot_norm")


def pld_h0_variance(kind: str, rho: float = float("inf")) -> float:
    """Per-block variance of the phase-lock indicator ``kind`` with the carrier out of lock
    (phase uniform) at block coherent SNR ``rho`` (module doc)."""
    if kind == "ratio":
        return 0.5
    if not rho > 0.0:
        raise ValueError(f"rho={rho}: must be > 0")
    if kind == "costas_norm":
        return 0.5 + 2.0 / rho + 1.0 / (rho * rho)
    if kind == "pilot_norm":
        return 0.5 + 0.5 / rho
    raise ValueError(f"pld kind {kind!r}: one of {PLD_KINDS}")


def pld_threshold(p_blk: float, tau_s: float, kind: str, rho: float = float("inf")) -> float:
    """Threshold of the smoothed phase-lock indicator for false-alarm probability
    ``p_blk`` per 20-ms block decision, smoothing time constant ``tau_s`` (module doc;
    the same expression the tracking kernel evaluates)."""
    if not 0.0 < p_blk < 0.5:
        raise ValueError(f"p_blk={p_blk}: must be in (0, 0.5)")
    if not tau_s > 0.0:
        raise ValueError(f"tau_s={tau_s}: must be > 0")
    al = min(1.0, 0.02 / tau_s)
    z = float(stats.norm.isf(p_blk))
    return z * math.sqrt(pld_h0_variance(kind, rho) * al / (2.0 - al))


def power_detector_window_s(T: float, p_fa_per_s: float, design_cn0_dbhz: float, p_miss: float = 1e-3,
                            windows=(1.0, 2.0, 4.0, 8.0)) -> float:
    """Shortest decision window (s, from ``windows``) for which the power detector, at
    ``p_fa_per_s`` false alarms per second (``p_fa_per_s * W`` per decision of a W-s
    window), misses a signal at ``design_cn0_dbhz`` with probability <= ``p_miss`` per
    decision; the longest window if none does. Longer windows trade detection latency
    for a lower threshold (module doc)."""
    for w in windows:
        thr = power_detector_threshold_dbhz(T, w, min(0.5, p_fa_per_s * w))
        if float(power_detector_pmiss(T, w, thr, design_cn0_dbhz)) <= p_miss:
            return float(w)
    return float(windows[-1])
