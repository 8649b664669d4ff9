"""BeiDou D1 (MEO/IGSO) and D2 (GEO) navigation messages on B1I/B3I: BCH(15,11)
parity, field extraction, ephemeris assembly.

Reference: BDS-SIS-ICD-B1I-3.0 (2019), 5.1.3 (BCH(15,11,1) with generator
g(X) = X^4 + X + 1, interleaving), 5.2.4 (D1 subframes 1-3), 5.3.3 (D2 subframe 1
pages 1-10). B3I carries the same D1/D2 messages (BDS-SIS-ICD-B3I-1.0).

u-blox RXM-SFRBX gives a subframe as 10 words, the 30-bit word in bits 29..0,
de-interleaved: word 1 is 15 plain bits (preamble, Rev, FraID) + one BCH codeword
(11 info + 4 parity); words 2-10 are ``info1 (11) | info2 (11) | parity1 (4) |
parity2 (4)``, i.e. two codewords ``info1|parity1`` and ``info2|parity2``. (Checked
on the real log: all 153 B3I subframes have zero syndrome in that arrangement.)
Field positions below are 0-based over the 300 bits with parity in place, as the
ICD figures number them minus one.

Times are BDT (BDT = GPST - 14 s, BDT week 0 = GPS week 1356); the records give
toe/toc in GPST like the RINEX reader, toe in BDT in ``toe_sys``.
"""
from __future__ import annotations

from ...constants import BDT_WEEK_OFFSET, GPS_BDT_OFFSET_S, SECONDS_PER_WEEK
from ..ephemeris import BDS_GEO_PRNS, DEFAULT_FIT_S
from ._bits import ICD_PI, bits, join_words, signed
from .gps_lnav import URA_M

PREAMBLE = 0x712   # 11100010010


def bch15_syndrome(c: int) -> int:
    """Remainder of the 15-bit codeword polynomial modulo X^4 + X + 1 (0 = valid)."""
    for i in range(14, 3, -1):
        if (c >> i) & 1:
            c ^= 0b10011 << (i - 4)
    return c & 0xF


def subframe_parity_fails(words) -> int:
    """Number of BCH codewords (of 19) with a non-zero syndrome in a u-blox D1/D2 subframe."""
    bad = 0
    for k, x in enumerate(words[:10]):
        x = int(x) & 0x3FFFFFFF
        if k == 0:
            bad += bch15_syndrome(x & 0x7FFF) != 0
            continue
        i1, i2, p1, p2 = x >> 19, (x >> 8) & 0x7FF, (x >> 4) & 0xF, x & 0xF
        bad += bch15_syndrome((i1 << 4) | p1) != 0
        bad += bch15_syndrome((i2 << 4) | p2) != 0
    return bad


def _u(x, s, n):
    return bits(x, 300, s + 1, n)


def _s(x, s, n):
    return signed(_u(x, s, n), n)


def _u2(x, s1, n1, s2, n2):
    return (_u(x, s1, n1) << n2) | _u(x, s2, n2)


def _s2(x, s1, n1, s2, n2):
    return signed(_u2(x, s1, n1, s2, n2), n1 + n2)


def _u3(x, s1, n1, s2, n2, s3, n3):
    return (_u2(x, s1, n1, s2, n2) << n3) | _u(x, s3, n3)


def header(x: int) -> tuple[int, int]:
    """(FraID, SOW in s of BDT week) of a 300-bit subframe."""
    return _u(x, 15, 3), _u2(x, 18, 8, 30, 12)


SC31 = ICD_PI * 2.0 ** -31
SC43 = ICD_PI * 2.0 ** -43


def d1_fields(fra: int, x: int) -> dict:
    """D1 subframe 1, 2 or 3 fields (SI units; toe/toc in BDT s of week)."""
    if fra == 1:
        return dict(
            sat_h1=_u(x, 42, 1), aodc=_u(x, 43, 5), urai=_u(x, 48, 4), wn=_u(x, 60, 13),
            toc=_u2(x, 73, 9, 90, 8) * 8.0, tgd1=_s(x, 98, 10) * 1e-10,
            tgd2=_s2(x, 108, 4, 120, 6) * 1e-10,
            alpha=(_s(x, 126, 8) * 2.0 ** -30, _s(x, 134, 8) * 2.0 ** -27,
                   _s(x, 150, 8) * 2.0 ** -24, _s(x, 158, 8) * 2.0 ** -24),
            beta=(_s2(x, 166, 6, 180, 2) * 2.0 ** 11, _s(x, 182, 8) * 2.0 ** 14,
                  _s(x, 190, 8) * 2.0 ** 16, _s2(x, 198, 4, 210, 4) * 2.0 ** 16),
            af2=_s(x, 214, 11) * 2.0 ** -66, af0=_s2(x, 225, 7, 240, 17) * 2.0 ** -33,
            af1=_s2(x, 257, 5, 270, 17) * 2.0 ** -50, aode=_u(x, 287, 5))
    if fra == 2:
        return dict(
            delta_n=_s2(x, 42, 10, 60, 6) * SC43, cuc=_s2(x, 66, 16, 90, 2) * 2.0 ** -31,
            m0=_s2(x, 92, 20, 120, 12) * SC31, e=_u2(x, 132, 10, 150, 22) * 2.0 ** -33,
            cus=_s(x, 180, 18) * 2.0 ** -31, crc=_s2(x, 198, 4, 210, 14) * 2.0 ** -6,
            crs=_s2(x, 224, 8, 240, 10) * 2.0 ** -6,
            sqrt_a=_u2(x, 250, 12, 270, 20) * 2.0 ** -19, toe_msb=_u(x, 290, 2))
    if fra == 3:
        return dict(
            toe_lsb=_u2(x, 42, 10, 60, 5), i0=_s2(x, 65, 17, 90, 15) * SC31,
            cic=_s2(x, 105, 7, 120, 11) * 2.0 ** -31,
            omega_dot=_s2(x, 131, 11, 150, 13) * SC43,
            cis=_s2(x, 163, 9, 180, 9) * 2.0 ** -31, idot=_s2(x, 189, 13, 210, 1) * SC43,
            omega0=_s2(x, 211, 21, 240, 11) * SC31, omega=_s2(x, 251, 11, 270, 21) * SC31)
    return {}


def d2_page(x: int) -> int:
    """Page number (1-10) of a D2 subframe-1 page."""
    return _u(x, 42, 4)


def d2_fields(pages: dict) -> dict:
    """Ephemeris fields from D2 subframe 1 pages 1, 3-10 (300-bit ints keyed by page)."""
    p1, p3, p4, p5, p6, p7, p8, p9, p10 = (pages[k] for k in (1, 3, 4, 5, 6, 7, 8, 9, 10))
    return dict(
        sat_h1=_u(p1, 46, 1), aodc=_u(p1, 47, 5), urai=_u(p1, 60, 4), wn=_u(p1, 64, 13),
        toc=_u2(p1, 77, 5, 90, 12) * 8.0, tgd1=_s(p1, 102, 10) * 1e-10,
        tgd2=_s(p1, 120, 10) * 1e-10,
        af0=_s2(p3, 100, 12, 120, 12) * 2.0 ** -33,
        af1=((_s(p3, 132, 4) << 18) | _u2(p4, 46, 6, 60, 12)) * 2.0 ** -50,
        af2=_s2(p4, 72, 10, 90, 1) * 2.0 ** -66, aode=_u(p4, 91, 5),
        delta_n=_s(p4, 96, 16) * SC43,
        cuc=((_s(p4, 120, 14) << 4) | _u(p5, 46, 4)) * 2.0 ** -31,
        m0=signed(_u3(p5, 50, 2, 60, 22, 90, 8), 32) * SC31,
        cus=_s2(p5, 98, 14, 120, 4) * 2.0 ** -31,
        e=((_u(p5, 124, 10) << 22) | _u2(p6, 46, 6, 60, 16)) * 2.0 ** -33,
        sqrt_a=_u3(p6, 76, 6, 90, 22, 120, 4) * 2.0 ** -19,
        cic=((_s(p6, 124, 10) << 8) | _u2(p7, 46, 6, 60, 2)) * 2.0 ** -31,
        cis=_s(p7, 62, 18) * 2.0 ** -31, toe=_u2(p7, 80, 2, 90, 15) * 8.0,
        i0=((_s2(p7, 105, 7, 120, 14) << 11) | _u2(p8, 46, 6, 60, 5)) * SC31,
        crc=_s2(p8, 65, 17, 90, 1) * 2.0 ** -6, crs=_s(p8, 91, 18) * 2.0 ** -6,
        omega_dot=((_s2(p8, 109, 3, 120, 16) << 5) | _u(p9, 46, 5)) * SC43,
        omega0=signed(_u3(p9, 51, 1, 60, 22, 90, 9), 32) * SC31,
        omega=((_s2(p9, 99, 13, 120, 14) << 5) | _u(p10, 46, 5)) * SC31,
        idot=_s2(p10, 51, 1, 60, 13) * SC43)


def _gpst(week_bdt: int, sow_bdt: float) -> tuple[int, float]:
    w = week_bdt + BDT_WEEK_OFFSET
    s = sow_bdt + GPS_BDT_OFFSET_S
    if s >= SECONDS_PER_WEEK:
        return w + 1, s - SECONDS_PER_WEEK
    return w, s


def make_record(prn: int, nav_type: str, f: dict, sow_tx: float) -> dict:
    """Ephemeris record (RINEX-reader keys) from D1/D2 fields ``f`` (BDT times)."""
    wn = f["wn"]
    toe_wk = wn - int(round((f["toe"] - sow_tx) / SECONDS_PER_WEEK))
    toc_wk = wn - int(round((f["toc"] - sow_tx) / SECONDS_PER_WEEK))
    toe_week, toe_sow = _gpst(toe_wk, f["toe"])
    toc_week, toc_sow = _gpst(toc_wk, f["toc"])
    return {
        "system": "C", "prn": prn, "nav_type": nav_type,
        "toe_week": toe_week, "toe_sow": toe_sow, "toe_sys": f["toe"],
        "toc_week": toc_week, "toc_sow": toc_sow,
        **{k: f[k] for k in ("sqrt_a", "e", "i0", "omega0", "omega", "m0", "delta_n",
                             "omega_dot", "idot", "cuc", "cus", "crc", "crs", "cic", "cis",
                             "af0", "af1", "af2")},
        "tgd": f["tgd1"], "tgd2": f["tgd2"], "health": f["sat_h1"], "iode": f["aode"],
        "iodc": f["aodc"], "accuracy_m": URA_M[f["urai"]], "ura_index": f["urai"],
        "fit_interval_s": DEFAULT_FIT_S["C"], "ttx_sow": float(sow_tx),
    }


class BdsAssembler:
    """Collects D1 subframes / D2 pages per satellite and emits each data set once.

    D1: subframes 1, 2, 3 of one frame (SOW s, s+6, s+12) with toc == toe. D2:
    subframe-1 pages 1, 3-10 of consecutive frames (SOW steps 6 s from page 1 to 3,
    then 3 s) with toc == toe. GEO satellites (C01-C05, C59-C63) use D2."""

    def __init__(self):
        self.d1: dict[int, dict] = {}
        self.d2: dict[int, dict] = {}
        self.done: set = set()
        self.records: list[dict] = []
        self.iono: dict = {}
        self.stats = {"subframes": 0, "parity_fail": 0, "ephemerides": 0}

    def add(self, prn: int, words) -> None:
        self.stats["subframes"] += 1
        if len(words) < 10 or subframe_parity_fails(words):
            self.stats["parity_fail"] += 1
            return
        x = join_words([int(w) & 0x3FFFFFFF for w in words[:10]], 30)
        if _u(x, 0, 11) != PREAMBLE:
            self.stats["parity_fail"] += 1
            return
        fra, sow = header(x)
        if prn in BDS_GEO_PRNS:
            if fra == 1:
                self._add_d2(prn, x, sow)
            return
        if fra not in (1, 2, 3):
            return
        st = self.d1.setdefault(prn, {})
        st[fra] = (sow, d1_fields(fra, x))
        if fra == 1:
            self.iono["BDSA"] = st[1][1]["alpha"]
            self.iono["BDSB"] = st[1][1]["beta"]
        if len(st) == 3 and st[2][0] == st[1][0] + 6 and st[3][0] == st[2][0] + 6:
            f = {**st[1][1], **st[2][1], **st[3][1]}
            f["toe"] = ((f["toe_msb"] << 15) | f["toe_lsb"]) * 8.0
            if f["toe"] == f["toc"]:
                self._emit(prn, "D1", f, st[1][0])

    def _add_d2(self, prn, x, sow):
        pg = d2_page(x)
        if not 1 <= pg <= 10:
            return
        st = self.d2.setdefault(prn, {})
        st[pg] = (sow, x)
        if pg != 10 or not all(k in st for k in (1, 3, 4, 5, 6, 7, 8, 9)):
            return
        s1 = st[1][0]
        expect = {1: s1, **{k: s1 + 6 + 3 * (k - 3) for k in range(3, 11)}}
        if any(st[k][0] != expect[k] for k in expect):
            return
        f = d2_fields({k: st[k][1] for k in expect})
        if f["toe"] == f["toc"]:
            self._emit(prn, "D2", f, s1)

    def _emit(self, prn, nav_type, f, sow_tx):
        key = (prn, f["aode"], f["toe"], f["toc"])
        if key not in self.done:
            self.done.add(key)
            self.records.append(make_record(prn, nav_type, f, sow_tx))
            self.stats["ephemerides"] += 1
