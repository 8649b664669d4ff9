"""Code signals for SPP: which pseudorange of each system, ionosphere-free pairs, and the
satellite group delay each signal needs.

Signals (RINEX 3 codes in preference order; RINEX 2 codes for GPS), carrier f:

=====  =====  ============  ==========================================================
sys    band   f (MHz)       group delay ``g`` subtracted from the broadcast clock
=====  =====  ============  ==========================================================
G      L1     1575.42       ``TGD``                         (IS-GPS-200 20.3.3.3.3.2)
G      L2     1227.60       ``gamma12 TGD``, gamma12 = (f1/f2)^2
G      L5     1176.45       ``gamma15 TGD`` (LNAV has no ISC: ISC_L5 neglected, ~ns)
E      E1     1575.42       ``BGD`` of the record's own pair (I/NAV: E1,E5b; F/NAV: E1,E5a)
E      E5a    1176.45       I/NAV: ``BGD_b + (gamma_a - 1) BGD_a``; F/NAV: ``gamma_a BGD_a``
E      E5b    1207.14       I/NAV: ``gamma_b BGD_b``; F/NAV: unknown
C      B1I    1561.098      ``TGD1`` (BDS-SIS-ICD: the D1/D2 clock refers to B3I)
C      B2I    1207.14       ``TGD2``
C      B3I    1268.52       0
C      B1C    1575.42       unknown from D1/D2 (TGD_B1Cp is in CNAV1 only)
C      B2a    1176.45       unknown from D1/D2
=====  =====  ============  ==========================================================

(Galileo OS SIS ICD 5.1.5: ``dt(E1) = dt_pair - BGD``, ``dt(E5) = dt_pair -
gamma BGD``, ``gamma = (f_E1/f_E5)^2``; an I/NAV clock ``dt_b`` relates to the F/NAV
clock by ``dt_a = dt_b - BGD_b + BGD_a``.) The single-frequency satellite clock is
``dt_s - g``; an unknown ``g`` (NaN) is taken as 0 and the SPP adds a stated variance.

Ionosphere-free code of a pair (f1 > f2), with ``a1 = f1^2/(f1^2 - f2^2)``,
``a2 = f2^2/(f1^2 - f2^2)``::

    P_IF  = a1 P1 - a2 P2          (first-order ionosphere cancels)
    dt_IF = a1 (dt_s - g1) - a2 (dt_s - g2) = dt_s - (a1 g1 - a2 g2)
    var   = a1^2 var1 + a2^2 var2  (L1/L2: a1 = 2.546, a2 = 1.546, sqrt -> 2.98)

For GPS L1/L2 and L1/L5 the TGD terms cancel exactly (``a1 g1 = a2 g2``): the LNAV
clock is the P1/P2 ionosphere-free clock (the P1-C1 bias of a C/A-code receiver,
~0.1-0.7 m, x2.55 in the combination, is corrected only with a CODE table:
:func:`deepnav.gnss.dcb.apply_p1c1`, ``solve_spp_obs(..., dcb=)``). Pair preference: GPS L1/L2, L1/L5; Galileo E1/E5a,
E1/E5b; BeiDou B1I/B3I, B1C/B2a, B1I/B2I. Doppler codes are the code's ``D``
sibling, C/N0 its ``S`` sibling (RINEX 2: ``C1 -> D1, S1``; ``P2 -> D2, S2``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import C_LIGHT, F_B1I, F_L1, F_L2, F_L5

__all__ = ["SIGNALS", "PAIRS", "UNKNOWN_GD_PAIRS", "SINGLE", "signal_id", "pair_codes_present",
           "group_delay_s", "CodeObs", "select_code_obs"]

F_E5B = 1207.14e6
F_B3I = 1268.52e6

#: (system, band, carrier Hz, RINEX codes in preference order)
SIGNALS = (
    ("G", "L1", F_L1, ("C1C", "C1", "P1", "C1W", "C1P", "C1X")),
    ("G", "L2", F_L2, ("C2W", "P2", "C2L", "C2X", "C2S", "C2P", "C2D", "C2")),
    ("G", "L5", F_L5, ("C5Q", "C5X", "C5I", "C5")),
    ("E", "E1", F_L1, ("C1C", "C1X", "C1B", "C1")),
    ("E", "E5a", F_L5, ("C5Q", "C5X", "C5I", "C5")),
    ("E", "E5b", F_E5B, ("C7Q", "C7X", "C7I", "C7")),
    ("C", "B1I", F_B1I, ("C2I", "C2X", "C2Q", "C1I", "C2")),
    ("C", "B2I", F_E5B, ("C7I", "C7X", "C7Q", "C7")),
    ("C", "B3I", F_B3I, ("C6I", "C6X", "C6Q", "C6")),
    ("C", "B1C", F_L1, ("C1P", "C1X", "C1D")),
    ("C", "B2a", F_L5, ("C5P", "C5X", "C5D")),
)
_ID = {(s, b): i for i, (s, b, _, _) in enumerate(SIGNALS)}
FREQ = np.array([f for _, _, f, _ in SIGNALS])

#: ionosphere-free pairs in preference order
PAIRS = {"G": (("L1", "L2"), ("L1", "L5")), "E": (("E1", "E5a"), ("E1", "E5b")),
         "C": (("B1I", "B3I"), ("B1C", "B2a"), ("B1I", "B2I"))}
#: pairs whose group delays no legacy broadcast message (LNAV, I/NAV, F/NAV, D1/D2)
#: carries: used only with ``unknown_gd=True`` (the SPP then adds gd_unknown_sigma_m)
UNKNOWN_GD_PAIRS = {("C", "B1C", "B2a")}
#: single-frequency signals in preference order
SINGLE = {"G": ("L1", "L2", "L5"), "E": ("E1", "E5a", "E5b"), "C": ("B1I", "B3I", "B2I", "B1C")}


def signal_id(system: str, band: str) -> int:
    return _ID[(system, band)]


def combination(sig1, sig2):
    """Per cell, the frequencies and coefficients of the code / phase a cell uses:
    ``(f1, dual, a1, a2)`` for signal ids ``sig1, sig2`` (..., ``sig2 = -1`` single
    frequency): ``f1`` Hz (L1 where ``sig1 < 0``), ``dual = sig2 >= 0``, and the
    ionosphere-free weights ``a1 = f1^2 / (f1^2 - f2^2)``, ``a2 = f2^2 / (f1^2 - f2^2)``
    (``X_IF = a1 X1 - a2 X2``; single frequency: 1, 0). Noise gain ``a1^2 + a2^2``."""
    sig1, sig2 = np.asarray(sig1), np.asarray(sig2)
    dual = sig2 >= 0
    f1 = np.where(sig1 >= 0, FREQ[np.clip(sig1, 0, None)], FREQ[0])
    f2 = np.where(dual, FREQ[np.clip(sig2, 0, None)], np.nan)
    den = f1 * f1 - np.where(dual, f2 * f2, 0.0)
    a1 = np.where(dual, f1 * f1 / den, 1.0)
    a2 = np.where(dual, np.nan_to_num(f2 * f2) / den, 0.0)
    return f1, dual, a1, a2


def group_delay_s(sig, nav, rec):
    """Group delay ``g`` (s) to subtract from the broadcast clock for signal ids
    ``sig`` (..., -1 = none) of the records ``rec`` (same shape, -1 = none); NaN where
    unknown (see the module table)."""
    sig = np.asarray(sig)
    rec = np.asarray(rec)
    g = np.full(sig.shape, np.nan)
    ok = (rec >= 0) & (sig >= 0)
    if not ok.any():
        return g
    r = rec[ok]
    t1 = np.nan_to_num(nav.tgd[r], nan=0.0)
    t2 = nav.tgd2[r]
    inav = nav.nav_type[r] == "INAV"
    out = np.full(r.shape, np.nan)
    s = sig[ok]
    gam = lambda f: (F_L1 / f) ** 2  # noqa: E731
    rule = {
        ("G", "L1"): t1, ("G", "L2"): gam(F_L2) * t1, ("G", "L5"): gam(F_L5) * t1,
        ("E", "E1"): t1,
        ("E", "E5a"): np.where(inav, t1 + (gam(F_L5) - 1.0) * t2, gam(F_L5) * t1),
        ("E", "E5b"): np.where(inav, gam(F_E5B) * t1, np.nan),
        ("C", "B1I"): t1, ("C", "B2I"): np.nan_to_num(t2, nan=0.0), ("C", "B3I"): 0.0 * t1,
    }
    for key, val in rule.items():
        m = s == _ID[key]
        if m.any():
            out[m] = np.broadcast_to(val, r.shape)[m]
    g[ok] = out
    return g


@dataclass(frozen=True)
class CodeObs:
    """Code measurements chosen per cell (E epochs, S satellites).

    pr (E,S) m: single-frequency code or the ionosphere-free combination; sig1, sig2
    (E,S) signal ids (index into :data:`SIGNALS`; sig2 = -1 for single frequency);
    prr (E,S) m/s pseudorange rate from Doppler (``-lambda D``, IF-combined when both
    Dopplers exist and ``doppler_if``), NaN if absent; cn0_1, cn0_2 (E,S) dB-Hz (NaN if
    absent); std1, std2 (E,S) m receiver-reported code sigma (NaN if absent); prr_std
    (E,S) m/s receiver-reported sigma of ``prr`` (``lambda sigma_D``, combined like the
    rate; NaN if absent). With ``select_code_obs(..., with_phase=True)`` also: phase (E,S)
    m carrier phase of the same signal or the same combination (``a1 lambda1 L1 - a2
    lambda2 L2``; the code's ``L`` sibling, NaN if absent), gf (E,S) m geometry-free phase
    ``lambda1 L1 - lambda2 L2`` of dual cells (NaN otherwise), slip (E,S) bool loss of
    lock (bit 0 of the LLI) on a phase used; else None. ``phase_breaks`` (E,S) int: the
    cumulative count of phase discontinuities (slips found by any test, arcs restarted)
    up to each epoch, set by ``deepnav process`` with ``[gnss] use_tdcp``
    (:func:`deepnav.process.phase_input.phase_breaks`): two epochs are on one continuous
    arc where the counts are equal (valid after selecting rows); else None."""

    pr: np.ndarray
    sig1: np.ndarray
    sig2: np.ndarray
    prr: np.ndarray
    cn0_1: np.ndarray
    cn0_2: np.ndarray
    std1: np.ndarray
    std2: np.ndarray
    prr_std: np.ndarray | None = None
    phase: np.ndarray | None = None
    gf: np.ndarray | None = None
    slip: np.ndarray | None = None
    phase_breaks: np.ndarray | None = None

    def counts(self, sats) -> dict:
        """{system: {'dual': n cells, 'single': n cells}}."""
        out = {}
        ok = np.isfinite(self.pr)
        for s in sorted({x[0] for x in sats}):
            col = np.array([x[0] == s for x in sats])
            out[s] = {"dual": int(np.sum(ok[:, col] & (self.sig2[:, col] >= 0))),
                      "single": int(np.sum(ok[:, col] & (self.sig2[:, col] < 0)))}
        return out


def _sibling(code: str, letter: str) -> str:
    if len(code) == 2 and code[0] == "P":          # RINEX 2 P1/P2 -> D1/D2, S1/S2
        return letter + code[1]
    return letter + code[1:]


def pair_codes_present(obs, systems: str = "GEC", unknown_gd: bool = False) -> bool:
    """False when no cell of ``obs`` can hold a two-frequency pair: for every system of
    ``systems`` and every pair :func:`select_code_obs` would try, one of the two bands
    has no code with a finite value in the file (e.g. a RINEX 2 file of C1 D1 S1). A
    cheap necessary condition (True does not mean a pair is observed): it spares
    :func:`deepnav.gnss.freq_policy.resolve_freq` a whole dual selection on
    single-frequency files."""
    def band_present(sys_, b):
        for code in SIGNALS[_ID[(sys_, b)]][3]:
            a = obs.obs.get(code)
            if a is not None and np.isfinite(a).any():
                return True
        return False
    for s in systems:
        for b1, b2 in PAIRS.get(s, ()):
            if (s, b1, b2) in UNKNOWN_GD_PAIRS and not unknown_gd:
                continue
            if band_present(s, b1) and band_present(s, b2):
                return True
    return False


def _get(obs, sats_col, code):
    a = obs.obs.get(code)
    return None if a is None else a[:, sats_col]


def select_code_obs(obs, systems: str = "GEC", dual: bool = True, doppler_if: bool = True,
                    std: dict | None = None, unknown_gd: bool = False,
                    with_phase: bool = False) -> tuple[tuple, CodeObs]:
    """Choose per cell the code measurement of an :class:`~deepnav.gnss.rinex_obs.ObsData`
    (see module doc): ionosphere-free where ``dual`` and a pair is observed, else the
    first single-frequency signal present. ``std`` optional {code: (E,S) m} receiver
    code sigmas (u-blox). A pair of :data:`UNKNOWN_GD_PAIRS` (BeiDou B1C/B2a, whose
    group delays only CNAV1/2 carry) is used only with ``unknown_gd``: otherwise such a
    satellite falls back to its single-frequency signal (B3I needs no group delay: the
    D1/D2 clock refers to it). ``with_phase``: also the carrier phase of each cell's
    signal (combination), the geometry-free phase and loss-of-lock flags (for carrier
    smoothing, :mod:`deepnav.gnss.smoothing`). Returns (sats, CodeObs) for the satellites
    of ``systems``."""
    cols = [j for j, s in enumerate(obs.sats) if s[0] in systems and s[0] in PAIRS]
    sats = tuple(obs.sats[j] for j in cols)
    E, S = obs.n_epochs, len(cols)
    shape = (E, S)
    pr = np.full(shape, np.nan)
    prr = np.full(shape, np.nan)
    sig1 = np.full(shape, -1, np.int64)
    sig2 = np.full(shape, -1, np.int64)
    cn1, cn2, sd1, sd2, rsd, ph, gfp = (np.full(shape, np.nan) for _ in range(7))
    slp = np.zeros(shape, bool)
    cols = np.asarray(cols, dtype=np.int64)
    sysv = np.array([s[0] for s in sats])
    std = std or {}

    def band(sys_, b):
        """(code, rate, cn0, std, rate std, phase m, loss of lock) arrays (E,S) of the
        first code present."""
        sid = _ID[(sys_, b)]
        c = np.full(shape, np.nan)
        d, n, sd, dsd, lp = (np.full(shape, np.nan) for _ in range(5))
        lk = np.zeros(shape, bool)
        for code in SIGNALS[sid][3]:
            a = _get(obs, cols, code)
            if a is None:
                continue
            m = np.isnan(c) & np.isfinite(a) & (sysv == sys_)[None, :]
            if not m.any():
                continue
            c[m] = a[m]
            for arr, key in ((d, _sibling(code, "D")), (n, _sibling(code, "S"))):
                x = _get(obs, cols, key)
                if x is not None:
                    arr[m] = x[m]
            if code in std:
                sd[m] = np.asarray(std[code], float)[:, cols][m]
            dkey = _sibling(code, "D")
            if dkey in std:
                dsd[m] = np.asarray(std[dkey], float)[:, cols][m]
            if with_phase:
                lkey = _sibling(code, "L")
                x = _get(obs, cols, lkey)
                if x is not None:
                    lp[m] = x[m]
                    f = obs.lli.get(lkey)
                    if f is not None:
                        f = np.asarray(f)[:, cols]
                        lk[m] = (f[m] > 0) & ((f[m] & 1) == 1)
        # RINEX 2 signal strength is in receiver units, not dB-Hz: not used as C/N0
        if obs.version < 3.0:
            n[:] = np.nan
        lam = C_LIGHT / SIGNALS[sid][2]
        return c, -lam * d, n, sd, lam * dsd, lam * lp, lk

    for s in sorted(set(sysv.tolist())):
        cache = {}

        def get(b):
            """band(s, b), or None when the file has none of the band's codes (its code
            array would be all NaN: no cell takes it)."""
            if b not in cache:
                cache[b] = band(s, b) if any(c in obs.obs for c in SIGNALS[_ID[(s, b)]][3]) else None
            return cache[b]
        if dual:
            for b1, b2 in PAIRS[s]:
                if (s, b1, b2) in UNKNOWN_GD_PAIRS and not unknown_gd:
                    continue
                if get(b1) is None or get(b2) is None:
                    continue
                c1, r1, n1, s1, q1, l1, k1 = get(b1)
                c2, r2, n2, s2, q2, l2, k2 = get(b2)
                m = np.isnan(pr) & np.isfinite(c1) & np.isfinite(c2)
                if not m.any():
                    continue
                f1, f2 = SIGNALS[_ID[(s, b1)]][2], SIGNALS[_ID[(s, b2)]][2]
                a1, a2 = f1 * f1 / (f1 * f1 - f2 * f2), f2 * f2 / (f1 * f1 - f2 * f2)
                pr[m] = a1 * c1[m] - a2 * c2[m]
                if doppler_if:
                    rif = a1 * r1 - a2 * r2
                    qif = np.sqrt((a1 * q1) ** 2 + (a2 * q2) ** 2)
                    prr[m] = np.where(np.isfinite(rif[m]), rif[m], r1[m])
                    rsd[m] = np.where(np.isfinite(rif[m]), qif[m], q1[m])
                else:
                    prr[m], rsd[m] = r1[m], q1[m]
                sig1[m], sig2[m] = _ID[(s, b1)], _ID[(s, b2)]
                cn1[m], cn2[m], sd1[m], sd2[m] = n1[m], n2[m], s1[m], s2[m]
                if with_phase:
                    ph[m] = (a1 * l1 - a2 * l2)[m]
                    gfp[m] = (l1 - l2)[m]
                    slp[m] = (k1 | k2)[m]
        for b in SINGLE[s]:
            if get(b) is None:
                continue
            c1, r1, n1, s1, q1, l1, k1 = get(b)
            m = np.isnan(pr) & np.isfinite(c1)
            if not m.any():
                continue
            pr[m], prr[m], sig1[m], rsd[m] = c1[m], r1[m], _ID[(s, b)], q1[m]
            cn1[m], sd1[m] = n1[m], s1[m]
            if with_phase:
                ph[m], slp[m] = l1[m], k1[m]
    extra = dict(phase=ph, gf=gfp, slip=slp) if with_phase else {}
    return sats, CodeObs(pr, sig1, sig2, prr, cn1, cn2, sd1, sd2, rsd, **extra)
