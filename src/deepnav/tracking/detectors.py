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
"""
from __future__ import annotations

import numpy as np
from scipy import stats

__all__ = ["power_detector_pfa", "power_detector_pmiss", "power_detector_threshold_dbhz"]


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
