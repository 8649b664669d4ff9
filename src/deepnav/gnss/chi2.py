"""Chi-square quantiles without scipy (the RAIM thresholds of :mod:`deepnav.gnss.spp_batch`).

``chi2_ppf(q, k)`` solves ``P(k/2, x/2) = q`` for x, ``P`` the regularized lower incomplete
gamma function (series for ``x < a + 1``, Lentz continued fraction for its complement
otherwise: Numerical Recipes 6.2), by Newton's method from the Wilson-Hilferty start;
relative accuracy ~1e-12 against ``scipy.stats.chi2.ppf`` (tests/gnss/test_chi2.py).
Importing scipy.stats costs ~0.5 s of a 1-s ``deepnav spp``; this costs nothing.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["chi2_ppf", "gammainc_lower"]


def gammainc_lower(a: float, x: float) -> float:
    """Regularized lower incomplete gamma ``P(a, x)``, a > 0, x >= 0."""
    if x <= 0.0:
        return 0.0
    lg = a * math.log(x) - x - math.lgamma(a)
    if x < a + 1.0:
        term = s = 1.0 / a
        ap = a
        for _ in range(1000):
            ap += 1.0
            term *= x / ap
            s += term
            if abs(term) < abs(s) * 1e-16:
                break
        return s * math.exp(lg)
    tiny = 1e-300
    b = x + 1.0 - a
    c = 1.0 / tiny
    d = 1.0 / b
    h = d
    for i in range(1, 1000):
        an = -i * (i - a)
        b += 2.0
        d = an * d + b
        d = tiny if abs(d) < tiny else d
        c = b + an / c
        c = tiny if abs(c) < tiny else c
        d = 1.0 / d
        dl = d * c
        h *= dl
        if abs(dl - 1.0) < 1e-16:
            break
    return 1.0 - math.exp(lg) * h


def _ppf1(q: float, k: float) -> float:
    if not 0.0 < q < 1.0 or k <= 0:
        return math.nan if not 0.0 <= q <= 1.0 or k <= 0 else (0.0 if q == 0.0 else math.inf)
    a = 0.5 * k
    # Wilson-Hilferty start
    z = _norm_ppf(q)
    x = max(k * (1.0 - 2.0 / (9.0 * k) + z * math.sqrt(2.0 / (9.0 * k))) ** 3, 1e-8)
    lo, hi = 0.0, max(2.0 * x, 1.0)
    while gammainc_lower(a, 0.5 * hi) < q:
        lo, hi = hi, 2.0 * hi
    x = min(max(x, lo), hi)
    for _ in range(200):          # Newton kept inside the bracket [lo, hi], else bisection
        f = gammainc_lower(a, 0.5 * x) - q
        if f < 0.0:
            lo = x
        else:
            hi = x
        dens = math.exp((a - 1.0) * math.log(0.5 * x) - 0.5 * x - math.lgamma(a)) * 0.5 if x > 0 else 0.0
        xn = x - f / dens if dens > 0.0 else 0.5 * (lo + hi)
        if not lo < xn < hi:
            xn = 0.5 * (lo + hi)
        if abs(xn - x) <= 1e-15 * x or hi - lo <= 1e-15 * hi:
            return xn
        x = xn
    return x


def _norm_ppf(p: float) -> float:
    """Standard normal quantile (rational approximation, |error| < 5e-4: a start only)."""
    t = math.sqrt(-2.0 * math.log(min(p, 1.0 - p)))
    z = t - (2.515517 + 0.802853 * t + 0.010328 * t * t) / (1.0 + 1.432788 * t + 0.189269 * t * t
                                                             + 0.001308 * t ** 3)
    return z if p > 0.5 else -z


def chi2_ppf(q, k):
    """Chi-square quantile: the x with ``P(chi2_k <= x) = q``; ``k`` scalar or array."""
    kk = np.asarray(k, dtype=float)
    out = np.array([_ppf1(float(q), float(v)) for v in kk.ravel()], dtype=float)
    return out.reshape(kk.shape) if kk.ndim else float(out[0])
