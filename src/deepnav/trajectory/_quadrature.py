"""Shared helpers of the truth generators: smooth steps, Euler rates, interval quadrature.

Interval quadrature
-------------------
The increments of a :class:`~deepnav.trajectory.base.Truth` are integrals of a
continuous truth function ``g(t)`` over each grid interval ``[t_k, t_k+1]``.
They are computed with ``n``-point Gauss-Legendre quadrature (exact for
polynomials of degree ``2n - 1``; default ``n = 4``, error ``O(h^9 g^(8))``).
The functions used here are only piecewise smooth (a thrust ramp starts, a
programme step ends): an interval that contains such a *breakpoint* in its
interior is split there and each piece is integrated with its own nodes, so
the quadrature never straddles a kink.

Smooth steps
------------
``cosine_step(s) = s - sin(2 pi s) / (2 pi)`` for ``0 <= s <= 1`` (0 before,
1 after). Its rate ``1 - cos(2 pi s)`` is a raised cosine, and its second
derivative ``2 pi sin(2 pi s)`` vanishes at both ends: the step is C2, so an
angle programme built from it has a C1 angular rate and finite angular
acceleration. ``raised_cosine(s) = (1 - cos(pi s)) / 2`` is C1 (used for
thrust envelopes: finite jerk, finite jump in snap).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "gl_nodes", "integrate_intervals", "cosine_step", "raised_cosine",
    "euler_lb_rates_to_w_b", "breakpoints_inside",
]

TWO_PI = 2.0 * math.pi


def gl_nodes(t, n=4):
    """Gauss-Legendre nodes of every interval of the grid ``t`` (N+1,).

    Returns ``(tau, w)``: node times ``(N, n)`` s and weights ``(N, n)`` s (the
    weights already include the interval length, ``sum(w, 1) = diff(t)``).
    """
    t = np.asarray(t, dtype=float)
    x, wx = np.polynomial.legendre.leggauss(n)
    t0 = t[:-1, None]
    h = np.diff(t)[:, None]
    tau = t0 + 0.5 * h * (x[None, :] + 1.0)
    return tau, 0.5 * h * wx[None, :]


def breakpoints_inside(t, breakpoints, rel_tol=1e-9):
    """Indices k of the grid intervals with a breakpoint strictly inside ``(t_k, t_k+1)``,
    and for each the sorted interior breakpoints (list of arrays)."""
    t = np.asarray(t, dtype=float)
    bps = np.unique(np.asarray(list(breakpoints), dtype=float))
    h = float(t[1] - t[0]) if t.size > 1 else 1.0
    tol = rel_tol * max(h, 1e-300)
    bps = bps[(bps > t[0] + tol) & (bps < t[-1] - tol)]
    out = {}
    for b in bps:
        k = int(np.searchsorted(t, b, side="right") - 1)
        if k < 0 or k >= t.size - 1:
            continue
        if b - t[k] <= tol or t[k + 1] - b <= tol:
            continue            # on a grid point: nothing to split
        out.setdefault(k, []).append(b)
    ks = sorted(out)
    return ks, [np.array(sorted(out[k])) for k in ks]


def integrate_intervals(g, t, n=4, breakpoints=()):
    """Integral of ``g`` over each interval of the grid ``t`` (N+1,): returns (N, m).

    ``g`` is a vectorized callable ``g(tau) -> (M, m)`` for node times ``tau (M,)``.
    Intervals containing a breakpoint are split there (see the module doc).
    """
    t = np.asarray(t, dtype=float)
    tau, w = gl_nodes(t, n)
    vals = np.asarray(g(tau.ravel()))
    m = vals.shape[-1]
    out = np.einsum("kn,knm->km", w, vals.reshape(tau.shape + (m,)))
    ks, bps = breakpoints_inside(t, breakpoints)
    if ks:
        # all split pieces in one vectorized call
        edges = [np.concatenate([[t[k]], b, [t[k + 1]]]) for k, b in zip(ks, bps)]
        sub_tau, sub_w = zip(*(gl_nodes(e, n) for e in edges))
        counts = [st.shape[0] for st in sub_tau]
        sv = np.asarray(g(np.concatenate([st.ravel() for st in sub_tau])))
        pos = 0
        for k, st, sw, c in zip(ks, sub_tau, sub_w, counts):
            seg = sv[pos: pos + c * n].reshape(c, n, m)
            pos += c * n
            out[k] = np.einsum("kn,knm->m", sw, seg)
    return out


@njit(cache=True)
def cosine_step(s):
    """C2 smooth step (value, d/ds, d2/ds2) of ``s`` (scalar): see the module doc."""
    if s <= 0.0:
        return 0.0, 0.0, 0.0
    if s >= 1.0:
        return 1.0, 0.0, 0.0
    a = TWO_PI * s
    return s - math.sin(a) / TWO_PI, 1.0 - math.cos(a), TWO_PI * math.sin(a)


@njit(cache=True)
def raised_cosine(s):
    """C1 ramp (value, d/ds) of ``s`` (scalar): ``(1 - cos(pi s)) / 2`` on [0, 1]."""
    if s <= 0.0:
        return 0.0, 0.0
    if s >= 1.0:
        return 1.0, 0.0
    return 0.5 * (1.0 - math.cos(math.pi * s)), 0.5 * math.pi * math.sin(math.pi * s)


def euler_lb_rates_to_w_b(pitch, yaw, roll, dpitch, dyaw, droll):
    """Body rate ``w_lb_b`` (..., 3) rad/s from launch-frame Euler angles and their rates.

    With ``C_bl = R1(roll) R2(yaw) R3(pitch)`` (:func:`deepnav.attitude.dcm_lb_from_euler`)::

        w_lb_b = [droll, 0, 0] + R1(roll) [0, dyaw, 0] + R1(roll) R2(yaw) [0, 0, dpitch]
               = [droll - sin(yaw) dpitch,
                  cos(roll) dyaw + sin(roll) cos(yaw) dpitch,
                  -sin(roll) dyaw + cos(roll) cos(yaw) dpitch]
    """
    sr, cr = np.sin(roll), np.cos(roll)
    sy, cy = np.sin(yaw), np.cos(yaw)
    return np.stack([droll - sy * dpitch,
                     cr * dyaw + sr * cy * dpitch,
                     -sr * dyaw + cr * cy * dpitch], axis=-1)
