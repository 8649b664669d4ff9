"""Navigation-message decoders: parity / CRC / BCH detection, known answers, and the
Galileo I/NAV field extraction against RTKLIB's decode_gal_inav on the real log."""
from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from deepnav.gnss.navmsg import NavDecoder
from deepnav.gnss.navmsg import beidou_d12 as B
from deepnav.gnss.navmsg import galileo_inav as G
from deepnav.gnss.navmsg import gps_lnav as L
from deepnav.gnss.navmsg._bits import crc24q

UBX = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "ubx-2025-08-28" / "gnss_1730.ubx"


@pytest.fixture(scope="module")
def subframes():
    """Raw RXM-SFRBX words of the real log by (gnssId, sigId): list of (svId, words)."""
    if not UBX.exists():
        pytest.skip(f"real test data not available: {UBX}")
    from pyubx2 import UBX_PROTOCOL, UBXReader
    out: dict = {}
    with open(UBX, "rb") as f:
        for raw, _ in UBXReader(f, protfilter=UBX_PROTOCOL, quitonerror=0, parsing=0):
            if raw[2:4] != b"\x02\x13":
                continue
            p = raw[6:-2]
            g, sv, sig, _, nw = struct.unpack_from("<5B", p)
            out.setdefault((g, sig), []).append((sv, struct.unpack_from(f"<{nw}I", p, 8)))
    return out


def test_crc24q_known_answer():
    # CRC-24Q (poly 0x864CFB, init 0): check value of "123456789" (reveng catalogue)
    assert crc24q(b"123456789") == 0xCDE703
    assert crc24q(b"") == 0


def test_bch15_generator():
    # g(X) = X^4 + X + 1 divides itself and its shifts; a single 1 does not
    for k in range(11):
        assert B.bch15_syndrome(0b10011 << k) == 0
    for k in range(15):
        assert B.bch15_syndrome(1 << k) != 0


def test_gps_parity_real_words_and_every_single_bit_error(subframes):
    """All 800 words of the 80 real L1 C/A subframes pass the IS-GPS-200 parity; a
    flip of any one of the 300 bits of a subframe is detected."""
    subs = [w for _, w in subframes[(0, 0)]]
    assert len(subs) == 80
    assert all(L.subframe_data(w)[0] == 0 for w in subs)
    w = list(subs[0])
    for word in range(10):
        for bit in range(30):
            bad = list(w)
            bad[word] ^= 1 << bit
            assert L.subframe_data(bad)[0] >= 1, (word, bit)


def test_gps_corrupt_subframe_rejected_and_counted(subframes):
    a = L.LnavAssembler()
    for sv, w in subframes[(0, 0)]:
        a.add(sv, w, 2381)
    assert a.stats == {"subframes": 80, "parity_fail": 0, "ephemerides": 4}
    b = L.LnavAssembler()
    for i, (sv, w) in enumerate(subframes[(0, 0)]):
        w = list(w)
        if sv == 10:
            w[4] ^= 1 << 17          # one data bit of every G10 subframe
        b.add(sv, w, 2381)
    n10 = sum(sv == 10 for sv, _ in subframes[(0, 0)])
    assert b.stats["parity_fail"] == n10 and b.stats["ephemerides"] == 3
    assert 10 not in {r["prn"] for r in b.records}


def test_galileo_crc_every_bit_of_the_page(subframes):
    """Every real E1-B page passes CRC-24Q; flipping any of the 196 protected bits
    (even 0-113, odd 0-81) or of the CRC itself fails it."""
    pages = [w for _, w in subframes[(2, 1)]]
    assert len(pages) == 396
    assert all(G.page_word(w)[0] in ("ok", "alert") for w in pages)
    w = list(pages[0])
    for part, nbits in ((0, 114), (4, 106)):
        for b in range(nbits):
            bad = list(w)
            word, pos = part + b // 32, 31 - b % 32
            bad[word] ^= 1 << pos
            assert G.page_word(bad)[0] in ("crc", "parts"), (part, b)


def test_beidou_bch_every_bit(subframes):
    subs = [w for _, w in subframes[(3, 4)]]
    assert len(subs) == 153 and all(B.subframe_parity_fails(w) == 0 for w in subs)
    w = list(subs[0])
    for word in range(10):
        for bit in range(30 if word else 15):
            bad = list(w)
            bad[word] ^= 1 << bit
            assert B.subframe_parity_fails(bad) >= 1, (word, bit)


def test_decoder_counts_damage_per_system(subframes):
    d = NavDecoder()
    for (g, sig), lst in subframes.items():
        for i, (sv, w) in enumerate(lst):
            w = list(w)
            if i == 0 and (g, sig) in ((0, 0), (2, 1), (3, 4)):
                w[2] ^= 1 << 20
            d.add(g, sv, sig, w, 2381, 408700.0)
    st = d.stats()
    assert st["G"]["parity_fail"] == 1 and st["E"]["parity_fail"] == 1
    assert st["C"]["parity_fail"] == 1
    assert st["not_decoded"]["E/sig8"] == 634        # E6-B C/NAV (HAS) pages


def test_galileo_fields_equal_rtklib_decode_gal_inav(subframes):
    """Our CRC-checked I/NAV words 1-5, handed to RTKLIB's own decode_gal_inav (with a
    word type 0 carrying WN/TOW), give the same ephemeris fields as our decoder.
    (Its return value is 0 because the UTC part needs word type 6, not given here.)"""
    p = pytest.importorskip("pyrtklib")
    U8 = getattr(p, "Arr1Dunsigned char")
    words: dict = {}
    for sv, w in subframes[(2, 1)]:
        st, x = G.page_word(w)
        if st == "ok":
            words.setdefault(sv, {})[x >> 122] = x
    n = 0
    for sv, ws in words.items():
        if not all(k in ws for k in (1, 2, 3, 4, 5)):
            continue
        f = {k: G.decode_word(ws[k])[1] for k in (1, 2, 3, 4, 5)}
        rec = G.make_record(sv, f, 2381, 408700.0)
        w0 = (2 << 120) | (f[5]["wn"] << 20) | f[5]["tow"]
        buf = U8(96)
        for i, c in enumerate(b"".join(x.to_bytes(16, "big") for x in
                                       [w0] + [ws[k] for k in (1, 2, 3, 4, 5)])):
            buf[i] = c
        e = p.eph_t()
        p.decode_gal_inav(buf, e, p.Arr1Ddouble(4), p.Arr1Ddouble(8))
        assert e.A > 0      # copied only when its word-type / IODnav checks pass
        pairs = {"sqrt_a": e.A ** 0.5, "e": e.e, "i0": e.i0, "omega0": e.OMG0,
                 "omega": e.omg, "m0": e.M0, "delta_n": e.deln, "omega_dot": e.OMGd,
                 "idot": e.idot, "crc": e.crc, "crs": e.crs, "cuc": e.cuc, "cus": e.cus,
                 "cic": e.cic, "cis": e.cis, "af0": e.f0, "af1": e.f1, "af2": e.f2,
                 "tgd2": e.tgd[0], "tgd": e.tgd[1], "toe_sys": e.toes}
        for k, v in pairs.items():
            assert rec[k] == pytest.approx(v, rel=1e-14, abs=1e-300), (sv, k)
        assert rec["iode"] == e.iode and rec["health"] == e.svh
        assert e.sat - p.NSATGPS - p.NSATGLO == sv
        n += 1
    assert n == 7


def test_bds_d1_sow_and_toe_consistency(subframes):
    """D1 sets need subframes 1-3 of one frame (SOW s, s+6, s+12) and toc == toe:
    feeding subframe 3 of another frame produces nothing."""
    a = B.BdsAssembler()
    subs = [(sv, w) for sv, w in subframes[(3, 4)] if sv == 21]
    for sv, w in subs:
        a.add(sv, w)
    assert a.stats["ephemerides"] == 1
    r = a.records[0]
    assert r["toe_sow"] == r["toe_sys"] + 14.0 and r["nav_type"] == "D1"
    assert r["toe_week"] == 2381 and r["health"] == 0
    assert np.isfinite(r["accuracy_m"])


# ------------------------------------------------------------------ synthetic messages
# Random broadcast bits with valid parity (the parity rules are the ones the real
# log validates above), decoded by our code and by RTKLIB's own field decoders
# (pyrtklib decode_frame / decode_bds_d1 / decode_bds_d2): an independent check of
# every field position and scale, including the messages this log does not carry
# (GPS subframe 4 page 18, BeiDou D2 GEO pages).

def _setb(x, n, start0, length, v):
    sh = n - start0 - length
    m = ((1 << length) - 1) << sh
    return (x & ~m) | ((v << sh) & m)


def _gps_words(data24):
    """10 data words (24 bits) -> u-blox words with IS-GPS-200 parity (D29*=D30*=0
    before each word, as the receiver delivers them: bits 31-30 zero)."""
    return [(d << 6) | L._parity(d, 0, 0) for d in data24]


def _gps_subframe(rng, sfid, fields=()):
    d = [int(v) for v in rng.integers(0, 1 << 24, 10)]
    d[0] = (0x8B << 16) | (d[0] & 0xFFFF)
    d[1] = (d[1] & ~(7 << 2)) | (sfid << 2)          # HOW bits 20-22 = subframe id
    x = 0
    for w in d:
        x = (x << 24) | w
    for s1, n, v in fields:                          # 1-based ICD bit over 300 -> data bit
        word, pos = (s1 - 1) // 30, (s1 - 1) % 30
        x = _setb(x, 240, word * 24 + pos, n, v)
    d = [(x >> (24 * (9 - k))) & 0xFFFFFF for k in range(10)]
    return d, _gps_words(d)


def _rtk_buf(p, data: bytes, size):
    buf = getattr(p, "Arr1Dunsigned char")(size)
    for i, c in enumerate(data):
        buf[i] = c
    return buf


@pytest.mark.parametrize("seed", range(5))
def test_gps_lnav_fields_equal_rtklib_decode_frame(seed):
    p = pytest.importorskip("pyrtklib")
    rng = np.random.default_rng(seed)
    iode = int(rng.integers(0, 256))
    subs = {1: _gps_subframe(rng, 1, [(211, 8, iode), (61, 10, 2381 % 1024)]),
            2: _gps_subframe(rng, 2, [(61, 8, iode)]),
            3: _gps_subframe(rng, 3, [(271, 8, iode)]),
            4: _gps_subframe(rng, 4, [(61, 2, 1), (63, 6, 56)]),     # page 18
            5: _gps_subframe(rng, 5, [(61, 2, 1), (63, 6, 0)])}      # dummy page
    ours = {}
    for sf, (d, words) in subs.items():
        nbad, x = L.subframe_data(words)
        assert nbad == 0
        sid, f = L.decode_subframe(x)
        assert sid == sf
        ours.update(f)
    # RTKLIB b34 decode_frame takes the whole 5-subframe frame without parity
    raw = b"".join(w.to_bytes(3, "big") for sf in range(1, 6) for w in subs[sf][0])
    eph = p.eph_t()
    ion, utc = p.Arr1Ddouble(8), p.Arr1Ddouble(8)
    assert p.decode_frame(_rtk_buf(p, raw, 150), eph, None, ion, utc) == 1
    pairs = {"sqrt_a": eph.A ** 0.5, "e": eph.e, "i0": eph.i0, "omega0": eph.OMG0,
             "omega": eph.omg, "m0": eph.M0, "delta_n": eph.deln, "omega_dot": eph.OMGd,
             "idot": eph.idot, "crc": eph.crc, "crs": eph.crs, "cuc": eph.cuc, "cus": eph.cus,
             "cic": eph.cic, "cis": eph.cis, "af0": eph.f0, "af1": eph.f1, "af2": eph.f2,
             "tgd": eph.tgd[0], "toe": eph.toes}
    for k, v in pairs.items():
        assert ours[k] == pytest.approx(v, rel=1e-14, abs=1e-300), k
    assert (ours["iodc"], ours["health"], ours["ura"]) == (eph.iodc, eph.svh, eph.sva)
    np.testing.assert_allclose(ours["alpha"] + ours["beta"], [ion[i] for i in range(8)],
                               rtol=1e-14)
    assert ours["a0"] == pytest.approx(utc[0], rel=1e-14, abs=1e-300)
    assert ours["a1"] == pytest.approx(utc[1], rel=1e-14, abs=1e-300)
    assert ours["tot"] == utc[2]
    assert ours["dt_ls"] == utc[4]
    # the assembler turns the same subframes into one record and the page-18 values
    a = L.LnavAssembler()
    for sf in (1, 2, 3, 4):
        a.add(7, subs[sf][1], 2381)
    assert a.stats["ephemerides"] == 1 and a.leap_seconds == ours["dt_ls"]
    assert a.records[0]["toe_week"] in (2380, 2381, 2382)


def _bch_word(info22):
    i1, i2 = info22 >> 11, info22 & 0x7FF
    p1, p2 = B.bch15_syndrome(i1 << 4), B.bch15_syndrome(i2 << 4)
    return (i1 << 19) | (i2 << 8) | (p1 << 4) | p2


def _bds_words(x300):
    """300-bit subframe (info bits in place) -> u-blox words with BCH parity."""
    out = []
    for k in range(10):
        w = (x300 >> (30 * (9 - k))) & 0x3FFFFFFF
        if k == 0:
            i = (w >> 4) & 0x7FF
            out.append((w & ~0x7FFF) | (i << 4) | B.bch15_syndrome(i << 4))
        else:
            out.append(_bch_word(w >> 8))
    return out


def _bds_subframe(rng, fields):
    x = int.from_bytes(rng.bytes(38), "big") >> 4
    x = _setb(x, 300, 0, 11, B.PREAMBLE)
    for s0, n, v in fields:
        x = _setb(x, 300, s0, n, v)
    words = _bds_words(x)
    xx = 0
    for w in words:
        xx = (xx << 30) | w
    return words, xx


def _pack38(x300):
    return (x300 << 4).to_bytes(38, "big")


_BDS_PAIRS = ("sqrt_a", "e", "i0", "omega0", "omega", "m0", "delta_n", "omega_dot", "idot",
              "crc", "crs", "cuc", "cus", "cic", "cis", "af0", "af1", "af2")


def _cmp_bds(rec, e):
    got = {"sqrt_a": e.A ** 0.5, "e": e.e, "i0": e.i0, "omega0": e.OMG0, "omega": e.omg,
           "m0": e.M0, "delta_n": e.deln, "omega_dot": e.OMGd, "idot": e.idot, "crc": e.crc,
           "crs": e.crs, "cuc": e.cuc, "cus": e.cus, "cic": e.cic, "cis": e.cis,
           "af0": e.f0, "af1": e.f1, "af2": e.f2}
    for k in _BDS_PAIRS:
        assert rec[k] == pytest.approx(got[k], rel=1e-14, abs=1e-300), k
    assert rec["tgd"] == pytest.approx(e.tgd[0], abs=1e-20)
    assert rec["tgd2"] == pytest.approx(e.tgd[1], abs=1e-20)
    assert (rec["iode"], rec["iodc"], rec["health"], rec["ura_index"]) == \
        (e.iode, e.iodc, e.svh, e.sva)
    assert rec["toe_sys"] == e.toes


@pytest.mark.parametrize("seed", range(5))
def test_bds_d1_fields_equal_rtklib(seed):
    p = pytest.importorskip("pyrtklib")
    rng = np.random.default_rng(100 + seed)
    sow = 6 * int(rng.integers(0, 100000))
    toe = int(rng.integers(0, 75600))              # toe * 8 s within the week
    subs = [
        _bds_subframe(rng, [(15, 3, 1), (18, 8, sow >> 12), (30, 12, sow & 0xFFF),
                            (60, 13, 1025), (73, 9, toe >> 8), (90, 8, toe & 0xFF)]),
        _bds_subframe(rng, [(15, 3, 2), (18, 8, (sow + 6) >> 12), (30, 12, (sow + 6) & 0xFFF),
                            (290, 2, toe >> 15), (132, 1, 0)]),
        _bds_subframe(rng, [(15, 3, 3), (18, 8, (sow + 12) >> 12),
                            (30, 12, (sow + 12) & 0xFFF), (42, 10, (toe >> 5) & 0x3FF),
                            (60, 5, toe & 0x1F)]),
    ]
    a = B.BdsAssembler()
    for words, _ in subs:
        assert B.subframe_parity_fails(words) == 0
        a.add(21, words)
    assert a.stats["ephemerides"] == 1
    e = p.eph_t()
    buf = _rtk_buf(p, b"".join(_pack38(x) for _, x in subs), 3 * 38)
    ion = p.Arr1Ddouble(8)
    # the ephemeris is copied out only when RTKLIB's frame/SOW/toc checks pass; its
    # return value is 0 because the UTC part needs subframe 5 page 10
    p.decode_bds_d1(buf, e, ion, p.Arr1Ddouble(8))
    assert e.A > 0
    _cmp_bds(a.records[0], e)
    np.testing.assert_allclose(list(a.iono["BDSA"]) + list(a.iono["BDSB"]),
                               [ion[i] for i in range(8)], rtol=1e-14)


@pytest.mark.parametrize("seed", range(5))
def test_bds_d2_geo_fields_equal_rtklib(seed):
    """D2 (GEO) ephemeris from subframe-1 pages 1-10, not present in the real log."""
    p = pytest.importorskip("pyrtklib")
    rng = np.random.default_rng(200 + seed)
    sow = 3 * int(rng.integers(0, 200000))
    toe = int(rng.integers(0, 75600))              # toe * 8 s within the week
    pages = {}
    for k in range(1, 11):
        s = sow if k == 1 else sow + 6 + 3 * (k - 3) if k >= 3 else sow + 3
        f = [(15, 3, 1), (18, 8, s >> 12), (30, 12, s & 0xFFF), (42, 4, k)]
        if k == 1:
            f += [(64, 13, 1025), (77, 5, toe >> 12), (90, 12, toe & 0xFFF)]
        if k == 5:
            f += [(124, 1, 0)]                     # e < 0.5 (RTKLIB reads its MSB signed)
        if k == 7:
            f += [(80, 2, toe >> 15), (90, 15, toe & 0x7FFF)]
        pages[k] = _bds_subframe(rng, f)
    a = B.BdsAssembler()
    for k in range(1, 11):
        assert B.subframe_parity_fails(pages[k][0]) == 0
        a.add(3, pages[k][0])                      # C03 is a GEO
    assert a.stats["ephemerides"] == 1 and a.records[0]["nav_type"] == "D2"
    e = p.eph_t()
    buf = _rtk_buf(p, b"".join(_pack38(pages[k][1]) for k in range(1, 11)), 10 * 38)
    p.decode_bds_d2(buf, e, p.Arr1Ddouble(8))   # 0: UTC needs subframe 5 page 102
    assert e.A > 0                              # copied only when page checks pass
    _cmp_bds(a.records[0], e)
