"""Carrier phase for the tight filter's TDCP rows (``[gnss] use_tdcp``, issue 20).

Continuity (:func:`phase_breaks`): the cycle-slip tests of
:func:`deepnav.gnss.cycle_slips.detect_slips` run over the whole observation file; a cell
of the process's code selection (satellite, the band of its signal, or either band of an
ionosphere-free pair) is broken at an epoch where the receiver's LLI, the half-cycle
state, a gap or the geometry-free test flags that band. The Doppler test's slips are
reported but do not break the arc: the filter screens every difference against the
INS-predicted phase change (:func:`deepnav.estimation._epoch.tdcp_screen`), which a hand's
or a car's acceleration between Doppler samples does not blur. The result is kept as a cumulative count per satellite, so two
epochs of a subset of rows are on one arc exactly where their counts are equal.

Measurement (:func:`tdcp_inputs`), per used epoch and satellite, m::

    ADR    = Phi_m - PRR dt                       (moved to the IMU sample time like the code)
    sigma^2 = phase_sigma^2 + (phase_sigma_el / sin el)^2 + (lambda / 2 pi)^2 B_L / (C/N0)

``Phi_m`` the carrier phase of the cell's signal (``lambda L``; the ionosphere-free
combination for a dual cell, :func:`deepnav.gnss.spp_signals.select_code_obs`), ``dt`` the
GNSS-minus-IMU time offset of the epoch, ``C/N0`` in Hz (from dB-Hz), ``B_L`` = 10 Hz the
PLL noise bandwidth of a consumer receiver (the thermal-noise term of a PLL, Kaplan &
Hegarty 2006 eq. 5.6 without the squaring-loss factor; 1.7 mm at 35 dB-Hz on L1); the
combination's noise gain ``a1^2 + a2^2`` multiplies the whole variance for a dual cell.
The clock, atmosphere and satellite-clock corrections are those of the pseudorange with
the ionosphere's phase-advance sign (:func:`deepnav.gnss.preprocess.prepare_tight`,
:func:`deepnav.process.gnss_input.signal_epochs`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import C_LIGHT

__all__ = ["PhaseBreaks", "phase_breaks", "tdcp_inputs", "PLL_BANDWIDTH_HZ"]

PLL_BANDWIDTH_HZ = 10.0


@dataclass(frozen=True, kw_only=True)
class PhaseBreaks:
    """``breaks (E,S)`` int cumulative count of discontinuities of each process cell;
    ``summary`` dict for the run's summary (slips per test, arcs started, the list of
    slips as (sow, sat, signal, tests)); ``slips`` the :class:`~deepnav.gnss.cycle_slips.Slip`
    list of the selected satellites."""

    breaks: np.ndarray
    summary: dict
    slips: list


def phase_breaks(obs, sats, code) -> PhaseBreaks:
    """Continuity of the carrier phase of ``code`` (the process's selection, satellites
    ``sats``) from the slip tests over ``obs`` (module doc)."""
    from ..gnss import spp_signals as sg
    from ..gnss.cycle_slips import FLAG_GAP, FLAG_GF, FLAG_HALF, FLAG_LLI, detect_slips
    res = detect_slips(obs)
    E, S = code.pr.shape
    col = {s: j for j, s in enumerate(obs.sats)}
    bad = FLAG_LLI | FLAG_HALF | FLAG_GAP | FLAG_GF      # the Doppler test: left to the filter (module doc)
    brk = np.zeros((E, S), bool)
    sig1, sig2 = np.asarray(code.sig1), np.asarray(code.sig2)
    for j, s in enumerate(sats):
        jo = col.get(s)
        if jo is None:
            continue
        for (sys_, band), fl in res.flags.items():
            if sys_ != s[0]:
                continue
            sid = sg.signal_id(sys_, band)
            uses = (sig1[:, j] == sid) | (sig2[:, j] == sid)
            brk[:, j] |= uses & ((fl[:, jo] & bad) != 0)
    mine = set(sats)
    slips = [x for x in res.slips if x.sat in mine]
    counts: dict = {}
    for x in slips:
        for t in x.tests:
            counts[t] = counts.get(t, 0) + 1
    summary = {"slips": len(slips), "by_test": counts, "arcs_started": int(res.arcs_started),
               "list": [[x.sow, x.sat, "+".join(x.tests)] for x in slips]}
    return PhaseBreaks(breaks=np.cumsum(brk, axis=0), summary=summary, slips=slips)


def tdcp_inputs(g, code, prr, dt, el):
    """``(adr (E,S) m, adr_sigma (E,S) m, breaks (E,S) int)`` of the used epochs (module doc):
    ``g`` the ``[gnss]`` section, ``code`` the used rows' CodeObs (with phase), ``prr``
    (E,S) m/s the rate used to move the phase to the IMU time, ``dt`` (E,) s the
    GNSS-minus-IMU offsets, ``el`` (E,S) rad."""
    from ..gnss import spp_signals as sg
    ph = np.asarray(code.phase, float)
    adr = ph - np.where(np.isfinite(prr), prr, 0.0) * np.asarray(dt, float)[:, None]
    f1, _dual, a1, a2 = sg.combination(code.sig1, code.sig2)
    sel = np.sin(np.clip(np.nan_to_num(el, nan=np.pi / 2), np.deg2rad(1.0), None))
    cn0 = np.asarray(code.cn0_1, float)
    cn0_hz = 10.0 ** (np.where(np.isfinite(cn0), cn0, 35.0) / 10.0)
    lam = C_LIGHT / f1
    var = g.phase_sigma ** 2 + (g.phase_sigma_el / sel) ** 2 + (lam / (2 * np.pi)) ** 2 * PLL_BANDWIDTH_HZ / cn0_hz
    sig = np.sqrt((a1 * a1 + a2 * a2) * var)
    brk = code.phase_breaks if code.phase_breaks is not None else np.zeros(ph.shape, np.int64)
    return adr, np.where(np.isfinite(adr), sig, 0.0), np.asarray(brk)
