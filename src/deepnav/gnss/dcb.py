"""CODE differential code bias (DCB) files and the P1-C1 correction of C/A code.

Format (CODE monthly products ``P1C1yymm.DCB``, ``P1P2yymm.DCB``, ``P2C2yymm.DCB``;
the same layout RTKLIB's ``readdcbf`` reads)::

    CODE'S MONTHLY GPS P1-C1 DCB SOLUTION, YEAR 2005, MONTH 04      (free title)
    ------------------------------------------------------------------
    DIFFERENTIAL (P1-C1) CODE BIASES FOR SATELLITES AND RECEIVERS:
    PRN / STATION NAME        VALUE (NS)  RMS (NS)
    ***   ****************    *****.***   *****.***
    G01                          -0.811     0.010        <- satellite row
    G     BAKE 40152M001         -2.816     0.003        <- receiver row (system, name)

A file may hold several ``DIFFERENTIAL (X-Y) CODE BIASES`` sections (X-Y one of P1-C1,
P1-P2, P2-C2). Values in ns; stored here in seconds.

Convention (CODE; RTKLIB ``pntpos.c``: ``if (code == CODE_L1C) P1 += P1_C1`` "C1->P1"):
the bias ``DCB_XY = b_X - b_Y`` of the satellite's code delays, so that a C/A
pseudorange made P1-equivalent is::

    P1 = C1 + c DCB_P1C1            (m; DCB_P1C1 in s, c the speed of light)

Why it matters: the broadcast GPS clock (LNAV ``af0..af2``) refers to the P1/P2
ionosphere-free combination (IS-GPS-200 20.3.3.3.3.2: the ``TGD`` terms cancel in
``(P2 - gamma P1) / (1 - gamma)``), so a receiver reporting C1 instead of P1 carries
``-c DCB_P1C1`` per satellite; the ionosphere-free code ``a1 C1 - a2 P2`` carries it
amplified: ``-a1 c DCB_P1C1`` with ``a1 = f1^2 / (f1^2 - f2^2) = 2.546`` (L1/L2).
Single frequency: ``-c DCB_P1C1`` (x1), with ``TGD`` applied as for P1.

Receiver classes (CODE): "C1/P2" receivers (non-cross-correlation, e.g. the Trimble
4700/5700 family) need the correction on C1 only; "C1/X2" cross-correlation receivers
form ``X2 = C1 + (P2 - P1)`` and need it on both C1 and X2 (``cross_correlation=True``);
"P1/P2" receivers need none. The satellite biases have zero mean over the
constellation (CODE's datum); a constant shift is absorbed by the receiver clock.
"""
from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field

import numpy as np

from ..constants import C_LIGHT
from ..io.compressed import read_text
from .errors import FormatError

__all__ = ["CodeDcb", "read_code_dcb", "apply_p1c1", "P1C1_CODES"]

_SECTION = re.compile(r"DIFFERENTIAL \((P1-C1|P1-P2|P2-C2)\) CODE BIASES")
_SAT = re.compile(r"^[GREJCS]\d\d$")
_TITLE_DATE = re.compile(r"YEAR\s+(\d{4}),\s*MONTH\s+(\d{1,2})")
#: plausibility bound on a satellite code bias (ns); real values are within +-30 ns
_MAX_NS = 1000.0

#: C/A (L1) code observables of GPS that the P1-C1 bias applies to (RINEX 2, RINEX 3)
P1C1_CODES = ("C1", "C1C")


@dataclass(frozen=True)
class CodeDcb:
    """Biases of one or more CODE DCB files.

    ``sat[kind][sat_id] = (value_s, rms_s)`` for kind ``'P1-C1'``, ``'P1-P2'``,
    ``'P2-C2'``; ``receivers[kind][(system, name)] = (value_s, rms_s)``; ``year``,
    ``month`` of the solution when the title states them (else None); ``path``."""

    sat: dict
    receivers: dict = field(default_factory=dict)
    year: int | None = None
    month: int | None = None
    path: str = ""

    def p1c1_s(self, sat_id: str) -> float:
        """P1-C1 bias (s) of a satellite, NaN if the table has none."""
        v = self.sat.get("P1-C1", {}).get(sat_id)
        return math.nan if v is None else v[0]


def _num(tok: str, path, lineno: int, name: str) -> float:
    try:
        v = float(tok)
    except ValueError:
        raise FormatError(path, lineno, name, f"expected a number (ns), got {tok!r}") from None
    if not math.isfinite(v) or abs(v) > _MAX_NS:
        raise FormatError(path, lineno, name, f"{tok} ns is not a plausible code bias "
                                              f"(|value| <= {_MAX_NS:g} ns)")
    return v


def read_code_dcb(path) -> CodeDcb:
    """Read a CODE DCB file (format in the module doc; plain or compressed, through
    :func:`deepnav.io.compressed.open_text`). Values are returned in seconds.

    Raises :class:`~deepnav.gnss.errors.FormatError` naming file and line for: a
    file with no ``DIFFERENTIAL (...) CODE BIASES`` section or no satellite row in it, a
    row of a table (between the ``***`` line and the first blank line after rows) that
    is neither a satellite nor a receiver row, a non-numeric / non-finite / implausible
    (> 1000 ns) value or rms, a negative rms, a satellite given twice in a section.
    """
    lines = read_text(path).splitlines()
    sat: dict = {}
    rcv: dict = {}
    kind = None
    in_table = False
    rows = 0
    year = month = None
    for i, raw in enumerate(lines, start=1):
        line = raw.rstrip()
        m = _SECTION.search(line)
        if m:
            kind = m.group(1)
            in_table = False
            sat.setdefault(kind, {})
            rcv.setdefault(kind, {})
            continue
        if kind is None:
            d = _TITLE_DATE.search(line)
            if d and year is None:
                year, month = int(d.group(1)), int(d.group(2))
            continue
        if not line.strip():
            if in_table and rows:        # a blank line after the rows ends the table
                in_table = False
            continue
        if line.startswith("***"):
            in_table, rows = True, 0
            continue
        if not in_table:         # column titles ("PRN / STATION NAME ...") or notes
            continue
        tok = line.split()
        if _SAT.match(tok[0]) and len(tok) >= 2:
            if len(tok) > 3:
                raise FormatError(path, i, "row", f"satellite row with {len(tok)} fields "
                                                  f"(expected 'PRN VALUE RMS'): {line.strip()!r}")
            v = _num(tok[1], path, i, "VALUE (NS)")
            r = _num(tok[2], path, i, "RMS (NS)") if len(tok) == 3 else math.nan
            if r < 0:
                raise FormatError(path, i, "RMS (NS)", f"negative rms {tok[2]}")
            if tok[0] in sat[kind]:
                raise FormatError(path, i, "PRN", f"{tok[0]} given twice in the "
                                                  f"{kind} section")
            sat[kind][tok[0]] = (v * 1e-9, r * 1e-9)
            rows += 1
        elif len(tok[0]) == 1 and tok[0] in "GREJCS" and len(tok) >= 4:
            # receiver row: system letter, station name (+ DOMES), value, rms
            v = _num(tok[-2], path, i, "VALUE (NS)")
            r = _num(tok[-1], path, i, "RMS (NS)")
            rcv[kind][(tok[0], " ".join(tok[1:-2]))] = (v * 1e-9, r * 1e-9)
            rows += 1
        else:
            raise FormatError(path, i, "row", f"neither a satellite row ('G01  value  rms') "
                                              f"nor a receiver row: {line.strip()!r}")
    if sat and not any(sat.values()):
        raise FormatError(path, None, None, "no satellite bias row in any "
                                            "'DIFFERENTIAL (...) CODE BIASES' section")
    if not sat:
        raise FormatError(path, None, None, "no 'DIFFERENTIAL (P1-C1|P1-P2|P2-C2) CODE "
                                            "BIASES' section: not a CODE DCB file")
    return CodeDcb(sat, rcv, year, month, str(path))


def apply_p1c1(obs, dcb: CodeDcb, cross_correlation: bool = False):
    """C/A code made P1-equivalent: ``C1 + c DCB_P1C1`` (m) for the GPS satellites of
    ``obs`` (a :class:`~deepnav.gnss.rinex_obs.ObsData`) in the codes of
    :data:`P1C1_CODES`; with ``cross_correlation`` (CODE class "C1/X2") also the L2
    code ``P2``/``C2W``/``C2P`` (``X2 = C1 + (P2 - P1)`` carries the same bias).

    Returns ``(obs2, report)``: a copy of ``obs`` with new arrays for the changed
    codes (the input is not modified) and ``{'applied': [sat...], 'missing': [sat...],
    'codes': [code...]}`` -- ``missing`` are GPS satellites with C/A code but no value
    in the table (left uncorrected)."""
    if "P1-C1" not in dcb.sat:
        raise FormatError(dcb.path, None, None, "the DCB file has no P1-C1 section "
                                                "(a P1-P2 file cannot correct C/A code)")
    sats = obs.sats
    corr = np.array([dcb.p1c1_s(s) * C_LIGHT if s[0] == "G" else 0.0 for s in sats])
    gps = np.array([s[0] == "G" for s in sats], bool)
    codes = [c for c in P1C1_CODES if c in obs.obs]
    if cross_correlation:
        codes += [c for c in ("P2", "C2W", "C2P") if c in obs.obs]
    new = dict(obs.obs)
    has = np.zeros(len(sats), bool)
    for c in codes:
        a = np.asarray(obs.obs[c], float)
        has |= np.isfinite(a).any(0) & gps
        new[c] = a + np.nan_to_num(corr)[None, :]
    applied = [s for s, h, v in zip(sats, has, corr) if h and np.isfinite(v)]
    missing = [s for s, h, v in zip(sats, has, corr) if h and not np.isfinite(v)]
    report = {"applied": applied, "missing": missing, "codes": codes,
              "cross_correlation": bool(cross_correlation)}
    return dataclasses.replace(obs, obs=new), report
