"""GPS LNAV (L1 C/A) subframes: parity, field extraction, ephemeris assembly.

Reference: IS-GPS-200 (rev. N), 20.3.2 (message structure), 20.3.3.3-20.3.3.5
(subframes 1-3, subframe 4 page 18), 20.3.5 (parity, Table 20-XIV).

A subframe is 10 words of 30 bits (24 data bits d1..d24 then 6 parity bits).
Bit numbers below are the ICD's 1-based numbers over the 300 bits of the
subframe (parity included), so ``bits(x, 300, 61, 10)`` is the week number.

Parity (Table 20-XIV) of a word, with ``D29*``, ``D30*`` the last two bits of the
previous word (0, 0 before word 1, whose predecessor is a word 10 whose
``t`` bits force them to zero)::

    D25 = D29* ^ d1^d2^d3^d5^d6^d10^d11^d12^d13^d14^d17^d18^d20^d23
    D26 = D30* ^ d2^d3^d4^d6^d7^d11^d12^d13^d14^d15^d18^d19^d21^d24
    D27 = D29* ^ d1^d3^d4^d5^d7^d8^d12^d13^d14^d15^d16^d19^d20^d22
    D28 = D30* ^ d2^d4^d5^d6^d8^d9^d13^d14^d15^d16^d17^d20^d21^d23
    D29 = D30* ^ d1^d3^d5^d6^d7^d9^d10^d14^d15^d16^d17^d18^d21^d22^d24
    D30 = D29* ^ d3^d5^d6^d8^d9^d10^d11^d13^d15^d19^d22^d23^d24

and the transmitted data bits are ``D_i = d_i ^ D30*``. u-blox RXM-SFRBX delivers
each word in bits 29..0 of a 32-bit value with ``D29*``, ``D30*`` in bits 31, 30 of
the same value. On the real log (80 subframes, 800 words) bit 30 is always 0 and
every word satisfies the equations with (bit 31, bit 30) as (D29*, D30*): the
receiver has already removed the polarity; the decoder still applies the ICD rule
(un-flip when ``D30*`` = 1) so either delivery passes.

Scale factors (Tables 20-I, 20-III): angles in semicircles are converted to rad
with the ICD's pi = 3.1415926535898.
"""
from __future__ import annotations

import math

from ...constants import SECONDS_PER_WEEK
from ._bits import ICD_PI, bits, bits2, sbits

PREAMBLE = 0x8B

# parity equations: 1-based data-bit indices (Table 20-XIV)
_EQ = (
    (1, 2, 3, 5, 6, 10, 11, 12, 13, 14, 17, 18, 20, 23),
    (2, 3, 4, 6, 7, 11, 12, 13, 14, 15, 18, 19, 21, 24),
    (1, 3, 4, 5, 7, 8, 12, 13, 14, 15, 16, 19, 20, 22),
    (2, 4, 5, 6, 8, 9, 13, 14, 15, 16, 17, 20, 21, 23),
    (1, 3, 5, 6, 7, 9, 10, 14, 15, 16, 17, 18, 21, 22, 24),
    (3, 5, 6, 8, 9, 10, 11, 13, 15, 19, 22, 23, 24),
)
_MASKS = tuple(sum(1 << (24 - i) for i in eq) for eq in _EQ)
# which of D29*/D30* enters each parity bit (0 -> D29*, 1 -> D30*)
_STAR = (0, 1, 0, 1, 1, 0)

#: URA index -> upper bound of the user range accuracy, m (IS-GPS-200 20.3.3.3.1.3);
#: index 15 means no accuracy prediction (NaN)
URA_M = (2.0, 2.8, 4.0, 5.7, 8.0, 11.3, 16.0, 32.0, 64.0, 128.0, 256.0, 512.0,
         1024.0, 2048.0, 4096.0, math.nan)


def _parity(d24: int, d29s: int, d30s: int) -> int:
    star = (d29s, d30s)
    p = 0
    for m, s in zip(_MASKS, _STAR):
        p = (p << 1) | ((bin(d24 & m).count("1") + star[s]) & 1)
    return p


def word_parity_ok(dword: int) -> tuple[bool, int]:
    """Check one u-blox GPS word (30-bit word in bits 29..0, D29*/D30* in bits 31/30).
    Returns (parity ok, source data bits d1..d24)."""
    d29s, d30s = (dword >> 31) & 1, (dword >> 30) & 1
    D = (dword >> 6) & 0xFFFFFF
    d = D ^ 0xFFFFFF if d30s else D
    return _parity(d, d29s, d30s) == (dword & 0x3F), d


def subframe_data(words) -> tuple[int, int]:
    """10 u-blox words -> (number of words failing parity, the 300-bit subframe with
    polarity-corrected data bits; parity bits kept in place so ICD bit numbers apply)."""
    nbad = 0
    x = 0
    for w in words:
        w = int(w) & 0xFFFFFFFF
        ok, d = word_parity_ok(w)
        nbad += not ok
        x = (x << 30) | (d << 6) | (w & 0x3F)
    return nbad, x


def _b(x, s, n):
    return bits(x, 300, s, n)


def _sb(x, s, n):
    return sbits(x, 300, s, n)


def decode_subframe(x: int) -> tuple[int, dict]:
    """Fields of a parity-checked 300-bit subframe: (subframe id, dict). Ids 1-3 give
    ephemeris fields (SI units), id 4 page 18 gives ``iono``/``utc`` fields; other
    ids/pages give only ``tow``."""
    tow = _b(x, 31, 17) * 6.0 - 6.0          # start of this subframe, s of week
    sfid = _b(x, 50, 3)
    f: dict = {"tow": tow}
    if sfid == 1:
        f.update(
            wn10=_b(x, 61, 10), l2codes=_b(x, 71, 2), ura=_b(x, 73, 4), health=_b(x, 77, 6),
            iodc=bits2(x, 300, 83, 2, 211, 8), l2p=_b(x, 91, 1),
            tgd=_sb(x, 197, 8) * 2.0 ** -31, toc=_b(x, 219, 16) * 16.0,
            af2=_sb(x, 241, 8) * 2.0 ** -55, af1=_sb(x, 249, 16) * 2.0 ** -43,
            af0=_sb(x, 271, 22) * 2.0 ** -31)
    elif sfid == 2:
        f.update(
            iode=_b(x, 61, 8), crs=_sb(x, 69, 16) * 2.0 ** -5,
            delta_n=_sb(x, 91, 16) * 2.0 ** -43 * ICD_PI,
            m0=bits2(x, 300, 107, 8, 121, 24, True) * 2.0 ** -31 * ICD_PI,
            cuc=_sb(x, 151, 16) * 2.0 ** -29,
            e=bits2(x, 300, 167, 8, 181, 24) * 2.0 ** -33,
            cus=_sb(x, 211, 16) * 2.0 ** -29,
            sqrt_a=bits2(x, 300, 227, 8, 241, 24) * 2.0 ** -19,
            toe=_b(x, 271, 16) * 16.0, fit_flag=_b(x, 287, 1))
    elif sfid == 3:
        f.update(
            cic=_sb(x, 61, 16) * 2.0 ** -29,
            omega0=bits2(x, 300, 77, 8, 91, 24, True) * 2.0 ** -31 * ICD_PI,
            cis=_sb(x, 121, 16) * 2.0 ** -29,
            i0=bits2(x, 300, 137, 8, 151, 24, True) * 2.0 ** -31 * ICD_PI,
            crc=_sb(x, 181, 16) * 2.0 ** -5,
            omega=bits2(x, 300, 197, 8, 211, 24, True) * 2.0 ** -31 * ICD_PI,
            omega_dot=_sb(x, 241, 24) * 2.0 ** -43 * ICD_PI,
            iode=_b(x, 271, 8), idot=_sb(x, 279, 14) * 2.0 ** -43 * ICD_PI)
    elif sfid == 4:
        f["sv_id"] = _b(x, 63, 6)
        if f["sv_id"] == 56:                   # page 18: ionosphere and UTC
            f.update(
                alpha=(_sb(x, 69, 8) * 2.0 ** -30, _sb(x, 77, 8) * 2.0 ** -27,
                       _sb(x, 91, 8) * 2.0 ** -24, _sb(x, 99, 8) * 2.0 ** -24),
                beta=(_sb(x, 107, 8) * 2.0 ** 11, _sb(x, 121, 8) * 2.0 ** 14,
                      _sb(x, 129, 8) * 2.0 ** 16, _sb(x, 137, 8) * 2.0 ** 16),
                a1=_sb(x, 151, 24) * 2.0 ** -50,
                a0=bits2(x, 300, 181, 24, 211, 8, True) * 2.0 ** -30,
                tot=_b(x, 219, 8) * 4096.0, wnt8=_b(x, 227, 8),
                dt_ls=_sb(x, 241, 8), wn_lsf8=_b(x, 249, 8), dn=_b(x, 257, 8),
                dt_lsf=_sb(x, 271, 8))
    return sfid, f


def full_week(wn_mod: int, modulus: int, ref_week: int) -> int:
    """Week number broadcast modulo ``modulus`` -> the full week nearest ``ref_week``."""
    return wn_mod + modulus * int(round((ref_week - wn_mod) / modulus))


def _align(week: int, sow: float, ref_sow: float) -> int:
    """Week of a time of week ``sow`` given near ``ref_sow`` of ``week`` (within half a week)."""
    d = sow - ref_sow
    if d > SECONDS_PER_WEEK / 2:
        return week - 1
    if d < -SECONDS_PER_WEEK / 2:
        return week + 1
    return week


def make_record(prn: int, s1: dict, s2: dict, s3: dict, ref_week: int) -> dict:
    """Ephemeris record dict (the keys :meth:`NavigationData.from_records` takes, as the
    RINEX reader builds them) from the fields of subframes 1-3 of one data set."""
    wn = full_week(s1["wn10"], 1024, ref_week)
    toc_week = _align(wn, s1["toc"], s1["tow"])
    toe_week = _align(wn, s2["toe"], s1["tow"])
    fit_h = 4.0 if s2["fit_flag"] == 0 else 6.0
    return {
        "system": "G", "prn": prn, "nav_type": "LNAV",
        "toe_week": toe_week, "toe_sow": s2["toe"], "toe_sys": s2["toe"],
        "toc_week": toc_week, "toc_sow": s1["toc"],
        "sqrt_a": s2["sqrt_a"], "e": s2["e"], "i0": s3["i0"], "omega0": s3["omega0"],
        "omega": s3["omega"], "m0": s2["m0"], "delta_n": s2["delta_n"],
        "omega_dot": s3["omega_dot"], "idot": s3["idot"], "cuc": s2["cuc"],
        "cus": s2["cus"], "crc": s3["crc"], "crs": s2["crs"], "cic": s3["cic"],
        "cis": s3["cis"], "af0": s1["af0"], "af1": s1["af1"], "af2": s1["af2"],
        "tgd": s1["tgd"], "tgd2": math.nan, "health": s1["health"], "iode": s2["iode"],
        "iodc": s1["iodc"], "accuracy_m": URA_M[s1["ura"]], "ura_index": s1["ura"],
        "fit_interval_s": fit_h * 3600.0, "ttx_sow": s1["tow"],
    }


class LnavAssembler:
    """Collects GPS LNAV subframes per satellite and emits each ephemeris data set once.

    :meth:`add` takes the 10 words of one subframe as u-blox delivers them and a
    reference GPST week (the receiver's, to resolve the 10-bit week number). A data
    set is complete when subframes 1, 2 and 3 agree on the issue of data
    (``IODC mod 256 == IODE(2) == IODE(3)``, IS-GPS-200 20.3.4.4)."""

    def __init__(self):
        self.sub: dict[int, dict] = {}
        self.done: set = set()
        self.records: list[dict] = []
        self.iono: dict = {}
        self.utc: tuple | None = None
        self.leap_seconds: int | None = None
        self.stats = {"subframes": 0, "parity_fail": 0, "ephemerides": 0}

    def add(self, prn: int, words, ref_week: int) -> None:
        self.stats["subframes"] += 1
        if len(words) < 10:
            self.stats["parity_fail"] += 1
            return
        nbad, x = subframe_data(words[:10])
        if nbad or bits(x, 300, 1, 8) != PREAMBLE:
            self.stats["parity_fail"] += 1
            return
        sfid, f = decode_subframe(x)
        if sfid in (1, 2, 3):
            st = self.sub.setdefault(prn, {})
            st[sfid] = f
            if len(st) == 3 and (st[1]["iodc"] & 0xFF) == st[2]["iode"] == st[3]["iode"]:
                key = (prn, st[1]["iodc"], st[2]["iode"], st[2]["toe"], st[1]["toc"])
                if key not in self.done:
                    self.done.add(key)
                    self.records.append(make_record(prn, st[1], st[2], st[3], ref_week))
                    self.stats["ephemerides"] += 1
        elif sfid == 4 and f.get("sv_id") == 56:
            self.iono["GPSA"] = f["alpha"]
            self.iono["GPSB"] = f["beta"]
            self.leap_seconds = int(f["dt_ls"])
            wnt = full_week(f["wnt8"], 256, ref_week)
            self.utc = (f["a0"], f["a1"], int(f["tot"]), wnt)
