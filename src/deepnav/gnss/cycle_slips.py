"""Cycle-slip detection per satellite and signal from receiver flags, Doppler and the
geometry-free phase (issue 20).

Conventions (checked on the real u-blox log and the 0759 station file): carrier phase
``L`` in cycles grows with the range (RINEX 3.05 5.2; u-blox ``cpMes`` the same), the
Doppler ``D`` (Hz) is positive for an approaching satellite, so the range rate is
``-lambda D`` (m/s) as in :class:`~deepnav.gnss.spp_signals.CodeObs` and
``dL/dt = -D`` (cycles/s). On the 134 s u-blox walk the median ``|dL + D dt|`` is
0.07 cycles against a median ``|dL - D dt|`` of ~500 cycles.

Tests, applied epoch by epoch to every cell (epoch k, satellite, signal) whose previous
epoch k' of the same signal had a phase:

``FLAG_LLI`` (1)
    LLI bit 0 (RINEX loss of lock; u-blox: lock time reset, decreased or
    inconsistent, or the sub-half-cycle state changed: :mod:`deepnav.gnss.ubx`).
``FLAG_HALF`` (2)
    LLI bit 1 (half-cycle ambiguity unresolved) changed between k' and k: the receiver
    may have added or removed half a cycle.
``FLAG_GAP`` (4)
    ``t_k - t_k' > max_gap_s``: the arc restarts (counted, not a slip).
``FLAG_DOPPLER`` (8)
    ``r = (L_k - L_k') + (D_k + D_k') (t_k - t_k') / 2`` cycles (trapezoidal Doppler
    integration), in metres ``lambda r``; with >= 4 continuing cells at the epoch their
    median (a common receiver term) is removed; slip if ``|r| > max(doppler_floor_cyc,
    doppler_k s / lambda)`` where ``s`` is 1.4826 x the median absolute residual of the
    epoch in metres (an epoch-adaptive bound: the Doppler is a sample, the phase an
    integral, and a hand-held antenna's acceleration between samples leaves
    decimetres at 4 Hz). ``doppler_k`` = 4 and the 0.25-cycle floor: with a
    prediction sigma of ~0.06 cycles (Doppler noise 0.08 Hz at 1 Hz), a half cycle is
    found >= 99 % for a bound below 0.36 cycles and a false alarm per epoch of 8
    satellites stays below 1e-3 for a bound above 0.23 cycles.
``FLAG_GF`` (16)
    geometry-free phase ``GF = lambda1 L1 - lambda2 L2`` (m) of the first two bands of
    the satellite (:data:`~deepnav.gnss.spp_signals.SINGLE` order) against its
    prediction: the previous value when the interval is below ``gf_linear_s`` (10 s:
    the ionosphere moves GF by < 1 cm, and extrapolation would multiply the phase
    noise by 2.4), else the linear extrapolation from the two previous epochs of the
    same GF arc; slip if ``|GF_k - GF_pred| > max(gf_thr_m, gf_k s)`` with ``s``
    1.4826 x the median absolute GF residual of the epoch (>= 4 satellites; both
    signals flagged; 0.05 m as RTKLIB's ``thresslip``; ``gf_k`` = 4: with 7 satellites
    the median absolute residual is itself noisy, and 6 x it exceeded a half cycle's
    0.095 m on the real 0759 file). The ionosphere changes
    GF smoothly; a 1-cycle L1 slip moves it 0.19 m, half a cycle 0.095 m; slips of
    equal cycle counts on L1 and L2 move it only 0.054 m per cycle (the Doppler test
    covers those where a Doppler exists).

A cell flagged by any of LLI, HALF, DOPPLER, GF is a slip: its arc restarts there (the
state after it is the new reference). Every slip is reported as :class:`Slip` (GPST,
satellite, signal, tests).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import C_LIGHT
from .spp_signals import SIGNALS, SINGLE, _sibling

__all__ = ["PhaseSignal", "Slip", "SlipResult", "phase_signals", "detect_slips", "FLAG_LLI",
           "FLAG_HALF", "FLAG_GAP", "FLAG_DOPPLER", "FLAG_GF", "TEST_NAMES"]

FLAG_LLI, FLAG_HALF, FLAG_GAP, FLAG_DOPPLER, FLAG_GF = 1, 2, 4, 8, 16
TEST_NAMES = {FLAG_LLI: "lli", FLAG_HALF: "half-cycle", FLAG_DOPPLER: "doppler", FLAG_GF: "gf"}
_SLIP = FLAG_LLI | FLAG_HALF | FLAG_DOPPLER | FLAG_GF


@dataclass(frozen=True)
class PhaseSignal:
    """One signal (system, band) over all satellites of the file: L (E,S) cycles, D (E,S)
    Hz (NaN absent), lli (E,S) int8 (-1 blank), wavelength lam m, codes (the L code used
    per cell, '' absent)."""

    system: str
    band: str
    lam: float
    L: np.ndarray
    D: np.ndarray
    lli: np.ndarray
    codes: np.ndarray


@dataclass(frozen=True)
class Slip:
    sow: float
    sat: str
    signal: str
    tests: tuple


@dataclass(frozen=True)
class SlipResult:
    """flags[(system, band)] (E,S) int bitmask (module doc); slips: every slip found, in
    time order; arcs_started: cells that started an arc (first epoch or after a gap)."""

    flags: dict
    slips: list
    arcs_started: int

    def counts(self) -> dict:
        """{test name: slips it found} (a slip found by two tests counts for both)."""
        out: dict = {}
        for s in self.slips:
            for t in s.tests:
                out[t] = out.get(t, 0) + 1
        return out


def phase_signals(obs, systems: str = "GEC") -> dict:
    """Carrier phase per (system, band) of :data:`~deepnav.gnss.spp_signals.SIGNALS` from an
    :class:`~deepnav.gnss.rinex_obs.ObsData`: per cell the ``L`` sibling of the first code
    of the band's preference list that has a phase, with that code's ``D`` and LLI."""
    E, S = obs.n_epochs, len(obs.sats)
    sysv = np.array([s[0] for s in obs.sats])
    out = {}
    for sys_, band, f, codes in SIGNALS:
        if sys_ not in systems or not (sysv == sys_).any():
            continue
        L = np.full((E, S), np.nan)
        D = np.full((E, S), np.nan)
        lli = np.full((E, S), -1, np.int8)
        used = np.full((E, S), "", dtype="<U3")
        for code in codes:
            lc = _sibling(code, "L")
            a = obs.obs.get(lc)
            if a is None:
                continue
            m = np.isnan(L) & np.isfinite(a) & (sysv == sys_)[None, :]
            if not m.any():
                continue
            L[m] = a[m]
            d = obs.obs.get(_sibling(code, "D"))
            if d is not None:
                D[m] = d[m]
            ll = obs.lli.get(lc)
            if ll is not None:
                lli[m] = ll[m]
            used[m] = lc
        if np.isfinite(L).any():
            out[(sys_, band)] = PhaseSignal(sys_, band, C_LIGHT / f, L, D, lli, used)
    return out


def _gf_pairs(signals) -> list:
    """(system, band1, band2): the first two bands with phase of each system."""
    pairs = []
    for s, bands in SINGLE.items():
        have = [b for b in bands if (s, b) in signals]
        if len(have) >= 2:
            pairs.append((s, have[0], have[1]))
    return pairs


def detect_slips(obs, signals: dict | None = None, max_gap_s: float | None = None,
                 doppler_floor_cyc: float = 0.25, doppler_k: float = 4.0,
                 gf_thr_m: float = 0.05, gf_k: float = 4.0, gf_linear_s: float = 10.0) -> SlipResult:
    """Run the module's tests over ``obs`` (an ObsData; ``signals`` from
    :func:`phase_signals` if not given). ``max_gap_s`` defaults to 2.5 x the median
    epoch interval. Returns a :class:`SlipResult`."""
    sig = phase_signals(obs) if signals is None else signals
    t = (obs.week - obs.week[0]) * 604800.0 + obs.sow
    E = t.size
    dts = np.diff(t)
    if max_gap_s is None:
        max_gap_s = 2.5 * float(np.median(dts)) if dts.size else 1.0
    keys = list(sig)
    S = len(obs.sats)
    flags = {k: np.zeros((E, S), np.int16) for k in keys}
    last_t = {k: np.full(S, np.nan) for k in keys}
    last = {k: (np.full(S, np.nan), np.full(S, np.nan), np.full(S, -1, np.int8)) for k in keys}
    pairs = _gf_pairs(sig)
    gf_hist = {p: (np.full(S, np.nan), np.full(S, np.nan)) for p in pairs}   # GF_k', GF_k''
    started = 0
    for k in range(E):
        cont, res_m = {}, {}
        for key in keys:
            s = sig[key]
            Lk, Dk, lk = s.L[k], s.D[k], s.lli[k]
            have = np.isfinite(Lk)
            pL, pD, pl = last[key]
            dt = t[k] - last_t[key]
            c = have & np.isfinite(pL) & (dt <= max_gap_s)
            fl = flags[key][k]
            fl[have & ~c] |= FLAG_GAP
            started += int(np.sum(have & ~c))
            fl[c & (lk >= 0) & ((lk & 1) == 1)] |= FLAG_LLI
            hk, hp = (lk >= 0) & ((lk & 2) == 2), (pl >= 0) & ((pl & 2) == 2)
            fl[c & (hk != hp)] |= FLAG_HALF
            r = (Lk - pL) + 0.5 * (Dk + pD) * dt
            cont[key] = c
            res_m[key] = np.where(c & np.isfinite(r), s.lam * r, np.nan)
        _doppler_test(sig, flags, k, res_m, doppler_floor_cyc, doppler_k)
        gf_res = {p: _gf_residual(sig, flags, k, p, cont, gf_hist[p], dts[k - 1] >= gf_linear_s
                                  if k else False) for p in pairs}
        _gf_flag(sig, flags, k, gf_res, gf_hist, gf_thr_m, gf_k)
        for key in keys:
            s = sig[key]
            have = np.isfinite(s.L[k])
            last_t[key][have] = t[k]
            for arr, v in zip(last[key], (s.L[k], s.D[k], s.lli[k])):
                arr[have] = v[have]
    slips = []
    for key in keys:
        ee, jj = np.nonzero(flags[key] & _SLIP)
        for e, j in zip(ee, jj):
            f = int(flags[key][e, j])
            slips.append(Slip(float(obs.sow[e]), obs.sats[j], f"{key[0]} {key[1]} "
                              f"{sig[key].codes[e, j]}", tuple(n for b, n in TEST_NAMES.items() if f & b)))
    slips.sort(key=lambda x: (x.sow, x.sat, x.signal))
    return SlipResult(flags, slips, started)


def _doppler_test(sig, flags, k, res_m, floor_cyc, kk):
    """FLAG_DOPPLER at epoch k from the residuals ``res_m`` (key -> (S,) m, NaN unused)."""
    allr = np.concatenate([v for v in res_m.values()]) if res_m else np.zeros(0)
    allr = allr[np.isfinite(allr)]
    if allr.size == 0:
        return
    med = float(np.median(allr)) if allr.size >= 4 else 0.0
    scale = 1.4826 * float(np.median(np.abs(allr - med))) if allr.size >= 4 else 0.0
    for key, r in res_m.items():
        lam = sig[key].lam
        thr = max(floor_cyc * lam, kk * scale)
        bad = np.isfinite(r) & (np.abs(r - med) > thr)
        flags[key][k][bad] |= FLAG_DOPPLER


def _gf_residual(sig, flags, k, pair, cont, hist, linear):
    """GF (S,) m at epoch k for ``pair`` (system, band1, band2) and its residual against
    the prediction from ``hist`` (GF at the previous epoch and the one before, NaN where
    the GF arc restarted); NaN where not tested."""
    s, b1, b2 = pair
    a, b = sig[(s, b1)], sig[(s, b2)]
    gf = a.lam * a.L[k] - b.lam * b.L[k]
    g1, g2 = hist
    both = cont[(s, b1)] & cont[(s, b2)]
    flagged = ((flags[(s, b1)][k] | flags[(s, b2)][k]) & (FLAG_LLI | FLAG_HALF)) > 0
    pred = np.where(np.isfinite(g2), 2.0 * g1 - g2, g1) if linear else g1
    test = both & np.isfinite(gf) & np.isfinite(pred) & ~flagged
    return gf, np.where(test, gf - pred, np.nan), both & ~flagged


def _gf_flag(sig, flags, k, gf_res, gf_hist, thr_m, kk):
    """FLAG_GF at epoch k from the residuals of :func:`_gf_residual`; updates the
    histories (a slip, a flag or a gap restarts the GF arc at the current value)."""
    allr = np.concatenate([r for _, r, _ in gf_res.values()]) if gf_res else np.zeros(0)
    allr = allr[np.isfinite(allr)]
    scale = 1.4826 * float(np.median(np.abs(allr - np.median(allr)))) if allr.size >= 4 else 0.0
    thr = max(thr_m, kk * scale)
    for (s, b1, b2), (gf, r, ok) in gf_res.items():
        bad = np.isfinite(r) & (np.abs(r) > thr)
        flags[(s, b1)][k][bad] |= FLAG_GF
        flags[(s, b2)][k][bad] |= FLAG_GF
        dop = ((flags[(s, b1)][k] | flags[(s, b2)][k]) & FLAG_DOPPLER) > 0
        restart = ~ok | bad | dop | ~np.isfinite(gf)
        g1, g2 = gf_hist[(s, b1, b2)]
        g2[:] = np.where(restart, np.nan, g1)
        g1[:] = gf
