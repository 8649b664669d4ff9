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
    (RTKLIB 2.4.3 b34 returns 0 for these sets after filling the fields -- one of its
    set-consistency checks -- which is why its UBX path decodes no Galileo ephemeris.)"""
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
