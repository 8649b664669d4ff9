"""Filter consistency: NEES of the error state and NIS of the innovations.

NEES at a stored-covariance epoch: ``e^T P^-1 e`` with ``e`` the actual error state in
the filter's convention (``dr = r_hat - r``, ``dv``, ``phi``; instrument and clock
residuals ``true - estimated``), computed on the correlation-scaled matrix for
conditioning. Over N Monte Carlo runs the average NEES of an n-state block is
chi-square(N n)/N distributed when the filter is consistent: its two-sided 95 % bounds
are ``chi2.ppf([0.025, 0.975], N n) / N``.

NEES adjusted for the truth's prior draw (:func:`prior_adjusted_mean`): when the truth's
initial errors are drawn from the filter's own ``P0`` (the presets: instrument errors from
the IMU spec, initial attitude, position and velocity errors from the filter's sigmas),
the NEES at t = 0 is an exact chi-square(n) sample of the *draw*, before the filter has
done anything. A campaign's mean NEES then carries the draw's own fluctuation: poorly
observable states keep their initial normalized error for the whole flight, so a set of
seeds whose draws happen to be large shows a "high" NEES however exact the filter is
(seeds 2015-2114 of the paper presets: instrument NEES 28.88 at t = 0, above the 100-run
band 25.58-28.46; docs/excitation_design.md section 7). With the t = 0 NEES ``X`` as a
control variate of known mean ``n``, ``Y - beta (X - n)`` (``Y`` the per-run statistic,
``beta = cov(Y, X) / var(X)``) estimates E[Y] without the draw's fluctuation; its mean
is ``n`` for a consistent filter, with the standard error returned.

NIS per epoch: the sum of ``res_i^2 / S_i`` of the accepted scalars (the batch value
``res^T S^-1 res`` is what the engine returns); summed over one-second windows and
divided by the number of scalars it is ~1 with bounds ``chi2.ppf(q, N D) / (N D)``.
"""
from __future__ import annotations

import numpy as np
from scipy.stats import chi2

__all__ = ["error_state", "nees", "nis_per_window", "chi2_bounds", "prior_adjusted_mean"]


def error_state(errors: dict, res, at_idx) -> np.ndarray:
    """(J, n) error state at IMU sample indices ``at_idx`` (a subset of ``res.out_idx``)."""
    L = res.layout
    pos = np.searchsorted(res.out_idx, at_idx)
    e = np.zeros((len(at_idx), L.n))
    e[:, L.pos] = errors["pos"][pos]
    e[:, L.vel] = errors["vel"][pos]
    e[:, L.att] = errors["att"][pos]
    for k, s in enumerate(L.param_index):
        if s >= 0:
            e[:, s] = -errors["params"][pos, k]
    if "clock" in L and "clock" in errors:
        e[:, L.clock] = -errors["clock"][pos]
    return e


def nees(e: np.ndarray, P: np.ndarray, idx=None) -> np.ndarray:
    """NEES (J,) of the states ``idx`` (all if None) from errors (J,n) and covariances (J,n,n)."""
    if idx is not None:
        e = e[:, idx]
        P = P[:, idx][:, :, idx]
    d = np.sqrt(np.einsum("jii->ji", P))
    z = e / d
    R = P / (d[:, :, None] * d[:, None, :])
    return np.einsum("ji,ji->j", z, np.linalg.solve(R, z[..., None])[..., 0])


def nis_per_window(res, dt: float, window_s: float = 1.0):
    """(t (W,), sum NIS (W,), dof (W,)) over consecutive windows."""
    t = res.meas_idx * dt
    if t.size == 0:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    w = np.floor(t / window_s).astype(np.int64)
    W = w.max() + 1
    s = np.bincount(w, weights=res.nis, minlength=W)
    d = np.bincount(w, weights=res.nmeas, minlength=W)
    return (np.arange(W) + 0.5) * window_s, s, d


def chi2_bounds(dof_total, n_runs: int, q=(0.025, 0.975)):
    """Bounds of the run-average of a chi-square statistic with ``dof_total`` dof per run."""
    dof_total = np.asarray(dof_total, dtype=float)
    lo = chi2.ppf(q[0], n_runs * dof_total) / n_runs
    hi = chi2.ppf(q[1], n_runs * dof_total) / n_runs
    return lo, hi


def prior_adjusted_mean(x0, y, dof: float):
    """Control-variate estimate of E[y] from per-run values ``y (N,)`` and the per-run NEES
    at t = 0 ``x0 (N,)``, whose mean is ``dof`` (module doc). Returns ``(estimate, standard
    error, beta)``; ``beta = cov(y, x0) / var(x0)`` (0 when ``x0`` does not vary or N < 3:
    the plain mean, its standard error)."""
    x0 = np.asarray(x0, dtype=float)
    y = np.asarray(y, dtype=float)
    if x0.shape != y.shape or x0.ndim != 1:
        raise ValueError(f"prior_adjusted_mean: x0 and y must be two (N,) arrays, got {x0.shape}, {y.shape}")
    n = y.size
    if n == 0:
        return np.nan, np.nan, np.nan
    vx = np.var(x0, ddof=1) if n >= 3 else 0.0
    beta = float(np.cov(y, x0)[0, 1] / vx) if vx > 0 else 0.0
    r = y - beta * (x0 - float(dof))
    se = float(np.std(r, ddof=1) / np.sqrt(n)) if n >= 2 else np.nan
    return float(r.mean()), se, beta
