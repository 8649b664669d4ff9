"""Galileo I/NAV (E1-B, E5b-I) pages: page assembly, CRC-24Q, word types 1-6.

Reference: Galileo OS SIS ICD issue 2.1, 4.3.2.1-4.3.2.3 (page layout and CRC),
4.3.5 (word types), 5.1.1-5.1.12 (parameters, SISA).

u-blox RXM-SFRBX gives one nominal page as 8 words of 32 bits: words 0-3 the even
part (120 bits + 8 pad), words 4-7 the odd part. Bits (0-based, MSB first)::

    even: 0 even/odd (=0) | 1 page type (0 nominal, 1 alert) | 2-113 data k (112) | 114-119 tail
    odd : 0 even/odd (=1) | 1 page type | 2-17 data j (16) | 18-81 reserved 1 (64) |
          82-105 CRC (24) | 106-113 reserved 2 | 114-119 tail

The CRC-24Q covers even bits 0-113 and odd bits 0-81 (196 bits). The 128-bit word
is data k + data j; its first 6 bits are the word type. Word layouts (0-based bit,
length, scale)::

    1: IODnav 6,10 | toe 16,14 x60 s | M0 30,32s 2^-31 sc | e 62,32 2^-33 | sqrtA 94,32 2^-19
    2: IODnav 6,10 | Omega0 16,32s | i0 48,32s | omega 80,32s (2^-31 sc) | IDOT 112,14s 2^-43 sc/s
    3: IODnav 6,10 | OmegaDot 16,24s 2^-43 | dn 40,16s 2^-43 | Cuc 56,16s | Cus 72,16s (2^-29 rad)
       | Crc 88,16s | Crs 104,16s (2^-5 m) | SISA 120,8
    4: IODnav 6,10 | SVID 16,6 | Cic 22,16s | Cis 38,16s (2^-29) | toc 54,14 x60 s
       | af0 68,31s 2^-34 | af1 99,21s 2^-46 | af2 120,6s 2^-59
    5: ai0 6,11 2^-2 | ai1 17,11s 2^-8 | ai2 28,14s 2^-15 | region 42,5 | BGD(E1,E5a) 47,10s 2^-32
       | BGD(E1,E5b) 57,10s 2^-32 | E5bHS 67,2 | E1BHS 69,2 | E5bDVS 71 | E1BDVS 72 | WN 73,12 | TOW 85,20
    6: A0 6,32s 2^-30 | A1 38,24s 2^-50 | dtLS 62,8s | t0t 70,8 x3600 | WN0t 78,8 | WNLSF 86,8
       | DN 94,3 | dtLSF 97,8s

Semicircles are converted with the ICD's pi = 3.1415926535898.
"""
from __future__ import annotations

import math

from ...constants import SECONDS_PER_WEEK
from ..ephemeris import DEFAULT_FIT_S
from ._bits import ICD_PI, bits, crc24q_bits, join_words, sbits
from .gps_lnav import full_week

GST_WEEK_OFFSET = 1024   # GPS week of the GST week-number origin (1999-08-22)


def sisa_m(n: int) -> float:
    """SISA index -> metres (OS SIS ICD 5.1.12); 255 (NAPA) and spares -> NaN."""
    if n < 50:
        return n * 0.01
    if n < 75:
        return 0.5 + (n - 50) * 0.02
    if n < 100:
        return 1.0 + (n - 75) * 0.04
    if n < 126:
        return 2.0 + (n - 100) * 0.16
    return math.nan


def page_word(words) -> tuple[str, int]:
    """8 u-blox words of one page -> (status, 128-bit word). Status: 'ok', 'alert'
    (alert page, no word), 'parts' (even/odd order wrong) or 'crc' (CRC mismatch)."""
    even = join_words(words[0:4], 32)
    odd = join_words(words[4:8], 32)
    if bits(even, 128, 1, 1) != 0 or bits(odd, 128, 1, 1) != 1:
        return "parts", 0
    crc_in = (bits(even, 128, 1, 114) << 82) | bits(odd, 128, 1, 82)
    if crc24q_bits(crc_in, 196) != bits(odd, 128, 83, 24):
        return "crc", 0
    if bits(even, 128, 2, 1) or bits(odd, 128, 2, 1):
        return "alert", 0
    return "ok", (bits(even, 128, 3, 112) << 16) | bits(odd, 128, 3, 16)


def _u(w, s, n):
    return bits(w, 128, s + 1, n)


def _s(w, s, n):
    return sbits(w, 128, s + 1, n)


def decode_word(w: int) -> tuple[int, dict]:
    """(word type, fields in SI units) of a 128-bit I/NAV word (types 0-6; others: {})."""
    t = _u(w, 0, 6)
    sc = ICD_PI * 2.0 ** -31
    if t == 1:
        return t, dict(iod=_u(w, 6, 10), toe=_u(w, 16, 14) * 60.0, m0=_s(w, 30, 32) * sc,
                       e=_u(w, 62, 32) * 2.0 ** -33, sqrt_a=_u(w, 94, 32) * 2.0 ** -19)
    if t == 2:
        return t, dict(iod=_u(w, 6, 10), omega0=_s(w, 16, 32) * sc, i0=_s(w, 48, 32) * sc,
                       omega=_s(w, 80, 32) * sc, idot=_s(w, 112, 14) * 2.0 ** -43 * ICD_PI)
    if t == 3:
        return t, dict(iod=_u(w, 6, 10), omega_dot=_s(w, 16, 24) * 2.0 ** -43 * ICD_PI,
                       delta_n=_s(w, 40, 16) * 2.0 ** -43 * ICD_PI,
                       cuc=_s(w, 56, 16) * 2.0 ** -29, cus=_s(w, 72, 16) * 2.0 ** -29,
                       crc=_s(w, 88, 16) * 2.0 ** -5, crs=_s(w, 104, 16) * 2.0 ** -5,
                       sisa=_u(w, 120, 8))
    if t == 4:
        return t, dict(iod=_u(w, 6, 10), svid=_u(w, 16, 6), cic=_s(w, 22, 16) * 2.0 ** -29,
                       cis=_s(w, 38, 16) * 2.0 ** -29, toc=_u(w, 54, 14) * 60.0,
                       af0=_s(w, 68, 31) * 2.0 ** -34, af1=_s(w, 99, 21) * 2.0 ** -46,
                       af2=_s(w, 120, 6) * 2.0 ** -59)
    if t == 5:
        return t, dict(ai=(_u(w, 6, 11) * 2.0 ** -2, _s(w, 17, 11) * 2.0 ** -8,
                           _s(w, 28, 14) * 2.0 ** -15),
                       bgd_e5a=_s(w, 47, 10) * 2.0 ** -32, bgd_e5b=_s(w, 57, 10) * 2.0 ** -32,
                       e5b_hs=_u(w, 67, 2), e1b_hs=_u(w, 69, 2), e5b_dvs=_u(w, 71, 1),
                       e1b_dvs=_u(w, 72, 1), wn=_u(w, 73, 12), tow=_u(w, 85, 20))
    if t == 6:
        return t, dict(a0=_s(w, 6, 32) * 2.0 ** -30, a1=_s(w, 38, 24) * 2.0 ** -50,
                       dt_ls=_s(w, 62, 8), t0t=_u(w, 70, 8) * 3600.0, wn0t=_u(w, 78, 8),
                       wn_lsf=_u(w, 86, 8), dn=_u(w, 94, 3), dt_lsf=_s(w, 97, 8))
    if t == 0:
        return t, dict(time=_u(w, 6, 2), wn=_u(w, 96, 12), tow=_u(w, 108, 20))
    return t, {}


def make_record(prn: int, w: dict, ref_week: int, ref_sow: float) -> dict:
    """Ephemeris record (RINEX-reader keys) from word types 1-5 of one IODnav."""
    w1, w2, w3, w4, w5 = (w[k] for k in (1, 2, 3, 4, 5))
    gst_week = full_week(w5["wn"], 4096, ref_week - GST_WEEK_OFFSET)
    week = gst_week + GST_WEEK_OFFSET
    t_tx = float(w5["tow"])
    toe_week = week - int(round((w1["toe"] - t_tx) / SECONDS_PER_WEEK))
    toc_week = week - int(round((w4["toc"] - t_tx) / SECONDS_PER_WEEK))
    health = (w5["e1b_dvs"] | (w5["e1b_hs"] << 1) | (w5["e5b_dvs"] << 6) | (w5["e5b_hs"] << 7))
    return {
        "system": "E", "prn": prn, "nav_type": "INAV",
        "toe_week": toe_week, "toe_sow": w1["toe"], "toe_sys": w1["toe"],
        "toc_week": toc_week, "toc_sow": w4["toc"],
        "sqrt_a": w1["sqrt_a"], "e": w1["e"], "i0": w2["i0"], "omega0": w2["omega0"],
        "omega": w2["omega"], "m0": w1["m0"], "delta_n": w3["delta_n"],
        "omega_dot": w3["omega_dot"], "idot": w2["idot"], "cuc": w3["cuc"], "cus": w3["cus"],
        "crc": w3["crc"], "crs": w3["crs"], "cic": w4["cic"], "cis": w4["cis"],
        "af0": w4["af0"], "af1": w4["af1"], "af2": w4["af2"],
        "tgd": w5["bgd_e5b"], "tgd2": w5["bgd_e5a"], "health": health, "iode": w1["iod"],
        "iodc": -1, "accuracy_m": sisa_m(w3["sisa"]), "fit_interval_s": DEFAULT_FIT_S["E"],
        "ttx_sow": t_tx,
    }


class InavAssembler:
    """Collects I/NAV pages per satellite; emits each (IODnav, toe, toc) data set once
    when word types 1-4 share an IODnav and a word type 5 (BGD, health, WN/TOW) is known."""

    def __init__(self):
        self.words: dict[int, dict] = {}
        self.done: set = set()
        self.records: list[dict] = []
        self.iono: dict = {}
        self.leap_seconds: int | None = None
        self.utc: tuple | None = None
        self.stats = {"subframes": 0, "crc_fail": 0, "alert": 0, "ephemerides": 0}

    def add(self, prn: int, words, ref_week: int, ref_sow: float) -> None:
        self.stats["subframes"] += 1
        if len(words) < 8:
            self.stats["crc_fail"] += 1
            return
        status, w = page_word(words)
        if status == "alert":
            self.stats["alert"] += 1
            return
        if status != "ok":
            self.stats["crc_fail"] += 1
            return
        t, f = decode_word(w)
        if not f:
            return
        st = self.words.setdefault(prn, {})
        st[t] = f
        if t == 5:
            self.iono["GAL"] = f["ai"]
        elif t == 6:
            self.leap_seconds = int(f["dt_ls"])
        if all(k in st for k in (1, 2, 3, 4, 5)) and \
                st[1]["iod"] == st[2]["iod"] == st[3]["iod"] == st[4]["iod"] and \
                st[4]["svid"] == prn:
            key = (prn, st[1]["iod"], st[1]["toe"], st[4]["toc"])
            if key not in self.done:
                self.done.add(key)
                self.records.append(make_record(prn, st, ref_week, ref_sow))
                self.stats["ephemerides"] += 1
