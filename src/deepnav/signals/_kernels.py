"""Compiled (numba) sample-level kernels: IF signal synthesis and E/P/L correlation.

Private module; the public entry points are :mod:`deepnav.signals.generator` and
:mod:`deepnav.signals.sample_channel`, which document the models. Plain numpy
references of both (``generator.synthesize_reference``, ``sample_channel.correlate_reference``)
are what these kernels are tested against.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

TWO_PI = 2.0 * math.pi


@njit(cache=True)
def synth_kernel(out_re, out_im, n0, fs, fif, T, tau_mid, tau_rate, ph_mid, f_d, amp, bit,
                 codes, code_len, chip_rate, is_complex):
    """Add the satellites' signals to out (samples n0 .. n0 + len(out) - 1).

    Per satellite s and interval k = floor(t / T) (t = n / fs): code delay
    tau(t) = tau_mid[k,s] + tau_rate[k,s] (t - t_mid,k) (chips), carrier phase
    phi(t) = ph_mid[k,s] + f_d[k,s] (t - t_mid,k) (cycles), received code phase
    p = R_c t - tau (chips, mod L). Real: amp D c(p) cos(2 pi (f_IF t + phi)) with
    amp = sqrt(2 C); complex: amp D c(p) exp(j 2 pi (f_IF t + phi)) with amp = sqrt(C).
    Within an interval the carrier is a unit-phasor recurrence started from the exact
    phase at the interval's first sample, and p is accumulated (linear in t).
    """
    N = out_re.shape[0]
    K = tau_mid.shape[0]
    ns = tau_mid.shape[1]
    for s in range(ns):
        L = code_len[s]
        for k in range(K):
            a = amp[k, s]
            if a == 0.0:
                continue
            ia = int(math.ceil(k * T * fs)) - n0
            ib = int(math.ceil((k + 1) * T * fs)) - n0 if k < K - 1 else N
            if ia < 0:
                ia = 0
            if ib > N:
                ib = N
            if ia >= ib:
                continue
            t = (n0 + ia) / fs
            dtm = t - (k + 0.5) * T
            p = chip_rate * t - (tau_mid[k, s] + tau_rate[k, s] * dtm)
            p = p - L * math.floor(p / L)
            dp = (chip_rate - tau_rate[k, s]) / fs
            ph = TWO_PI * ((fif * t - math.floor(fif * t)) + ph_mid[k, s] + f_d[k, s] * dtm)
            zr = math.cos(ph)
            zi = math.sin(ph)
            w = TWO_PI * (fif + f_d[k, s]) / fs
            rr = math.cos(w)
            ri = math.sin(w)
            g = a * bit[k, s]
            for i in range(ia, ib):
                c = g * codes[s, int(p)]
                out_re[i] += c * zr
                if is_complex:
                    out_im[i] += c * zi
                tmp = zr * rr - zi * ri
                zi = zr * ri + zi * rr
                zr = tmp
                p += dp
                if p >= L:
                    p -= L


@njit(cache=True)
def correlate_kernel(x_re, x_im, is_complex, i0, n, fs, theta0, fnco, p0, prate, codes, code_len,
                     half_d, out):
    """E/P/L correlation of samples i0 .. i0+n-1 for every channel c:

        z_m = x[i0+m] exp(-j 2 pi (theta0[c] + fnco[c] m / fs))     (carrier wipe-off)
        p_m = p0[c] + prate[c] m / fs                                (replica code phase, chips)
        E = sum z_m c(p_m + half_d), P = sum z_m c(p_m), L = sum z_m c(p_m - half_d)

    ``codes[c]`` holds the code tiled three times; indices are taken at p + L (p kept in
    [0, L)). ``out[c]`` = (IE, QE, IP, QP, IL, QL), unnormalised. Carrier by a unit
    phasor recurrence started from cos/sin of theta0 (error ~ n * 1e-16).
    """
    nch = theta0.shape[0]
    for c in range(nch):
        L = code_len[c]
        w = -TWO_PI * fnco[c] / fs
        rr = math.cos(w)
        ri = math.sin(w)
        zr = math.cos(-TWO_PI * theta0[c])
        zi = math.sin(-TWO_PI * theta0[c])
        p = p0[c] - L * math.floor(p0[c] / L)
        dp = prate[c] / fs
        hd = half_d[c]
        ie = 0.0
        qe = 0.0
        ip = 0.0
        qp = 0.0
        il = 0.0
        ql = 0.0
        cd = codes[c]
        for m in range(n):
            xr = x_re[i0 + m]
            if is_complex:
                xi = x_im[i0 + m]
                br = xr * zr - xi * zi
                bi = xr * zi + xi * zr
            else:
                br = xr * zr
                bi = xr * zi
            ce = cd[int(p + L + hd)]
            cp = cd[int(p + L)]
            cl = cd[int(p + L - hd)]
            ie += br * ce
            qe += bi * ce
            ip += br * cp
            qp += bi * cp
            il += br * cl
            ql += bi * cl
            t = zr * rr - zi * ri
            zi = zr * ri + zi * rr
            zr = t
            p += dp
            if p >= L:
                p -= L
        out[c, 0] = ie
        out[c, 1] = qe
        out[c, 2] = ip
        out[c, 3] = qp
        out[c, 4] = il
        out[c, 5] = ql


def code_tables(codes: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Stack codes tiled three times into one (nch, 3 Lmax) float64 table + lengths."""
    lmax = max(c.size for c in codes)
    tab = np.zeros((len(codes), 3 * lmax))
    for i, c in enumerate(codes):
        tab[i, :3 * c.size] = np.tile(c.astype(np.float64), 3)
    return tab, np.array([c.size for c in codes], dtype=np.float64)
