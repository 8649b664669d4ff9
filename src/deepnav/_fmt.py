"""Fixed-point text of many numbers at once, exactly as Python's ``'%w.df' % v`` writes
each: the .pos writer (:mod:`deepnav.io.pos_writer`) formats ~60 000 numbers for a day at
30 s, ~0.3 us each through Python's formatting; NumPy builds the same characters at once
and hands back the few values it cannot render exactly (the caller formats those with
Python). A call costs ~80 us whatever its size: for a few hundred numbers (one SVG track)
Python's own formatting is faster, so the figures keep it.
"""
from __future__ import annotations

import numpy as np

__all__ = ["fixed"]

_POW10 = 10 ** np.arange(19, dtype=np.int64)            # 1, 10, ..., 1e18


def fixed(x, width: int, dec: int | None):
    """``'%{width}.{dec}f' % v`` (``'%{width}d'`` for ``dec=None``, integers) of every
    element of x (n,) as an (n, width) ASCII array, and a mask (n,) of the elements not
    rendered so (non-finite, wider than ``width``, or a rounding too close to a half to
    decide from the scaled float): those rows are formatted by Python instead.

    The digits are those of ``k = rint(|x| 10^dec)``: the product has one rounding error
    (<= half an ulp), so ``k`` is the correctly rounded value unless ``|x| 10^dec`` lies
    within two ulps of a half-integer, which is flagged (``printf`` and Python round
    the exact binary value, half to even). The sign is the sign bit (``-0.0000`` as
    Python writes it)."""
    x = np.asarray(x).reshape(-1)
    n = x.shape[0]
    out = np.full((n, width), 32, np.uint8)
    if dec is None:
        k = x.astype(np.int64)
        bad = np.zeros(n, bool)
        neg = k < 0
        k = np.abs(k)
    else:
        with np.errstate(invalid="ignore", over="ignore"):
            y = np.abs(x.astype(float)) * 10.0 ** dec
            bad = ~(y < 2.0 ** 52) | (np.abs(y - np.floor(y) - 0.5) <= 2.0 * np.spacing(y))
        neg = np.signbit(x)
        k = np.rint(np.where(bad, 0.0, y)).astype(np.int64)
        f = k % 10 ** dec
        k = k // 10 ** dec
        for c in range(width - 1, width - 1 - dec, -1):
            out[:, c] = 48 + f % 10
            f = f // 10
        out[:, width - 1 - dec] = 46                     # '.'
    unit = width - 1 - (0 if dec is None else dec + 1)   # column of the units digit
    nd = np.maximum(np.searchsorted(_POW10, k, side="right"), 1)   # digits of the integer part
    first = unit + 1 - nd                                # column of the leading digit
    for c in range(unit, -1, -1):
        out[:, c] = np.where((k == 0) & (c != unit), 32, 48 + k % 10)
        k = k // 10
        if not k.any():
            break
    bad |= (first < 0) | (neg & (first == 0))            # does not fit: Python widens the field
    m = np.flatnonzero(neg & ~bad)
    out[m, first[m] - 1] = 45                            # '-'
    return out, bad

