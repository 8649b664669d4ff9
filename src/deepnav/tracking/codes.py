"""PRN spreading-code generators: GPS L1 C/A (IS-GPS-200) and BeiDou B1I (BDS-SIS-ICD-B1I).

Chips are returned as ``int8`` values in {+1, -1} with the mapping
logic 0 -> +1, logic 1 -> -1 (so a product of chips is the XOR of bits), or as
logic bits {0, 1} with ``bits=True``.

GPS C/A (IS-GPS-200, 3.3.2.3): two 10-stage LFSRs, both initialised to all ones,

    G1(x) = 1 + x^3 + x^10
    G2(x) = 1 + x^2 + x^3 + x^6 + x^8 + x^9 + x^10

    CA_prn[n] = G1_10[n] XOR G2_s1[n] XOR G2_s2[n]

where G1_10 is the output (stage 10) of G1 and G2_s1, G2_s2 are the two G2 stages
selected for that PRN (the "code phase selection" of IS-GPS-200 Table 3-Ia).
Period 1023 chips, 1.023 Mchip/s.

BeiDou B1I (BDS-SIS-ICD-B1I 3.0, 5.2): two 11-stage LFSRs, both initialised to
01010101010 (stage 1 .. stage 11),

    G1(x) = 1 + x + x^7 + x^8 + x^9 + x^10 + x^11
    G2(x) = 1 + x + x^2 + x^3 + x^4 + x^5 + x^8 + x^9 + x^11

    B1I_prn[n] = G1_11[n] XOR (XOR of the G2 stages of the phase assignment)

The 2047-chip Gold sequence is truncated by one chip to 2046 chips (2.046 Mchip/s).
"""
from __future__ import annotations

import numpy as np

# IS-GPS-200 Table 3-Ia: G2 stages combined for PRN 1..32 (1-based stage numbers).
GPS_CA_G2_TAPS: dict[int, tuple[int, int]] = {
    1: (2, 6), 2: (3, 7), 3: (4, 8), 4: (5, 9), 5: (1, 9), 6: (2, 10), 7: (1, 8),
    8: (2, 9), 9: (3, 10), 10: (2, 3), 11: (3, 4), 12: (5, 6), 13: (6, 7),
    14: (7, 8), 15: (8, 9), 16: (9, 10), 17: (1, 4), 18: (2, 5), 19: (3, 6),
    20: (4, 7), 21: (5, 8), 22: (6, 9), 23: (1, 3), 24: (4, 6), 25: (5, 7),
    26: (6, 8), 27: (7, 9), 28: (8, 10), 29: (1, 6), 30: (2, 7), 31: (3, 8),
    32: (4, 9),
}

# BDS-SIS-ICD-B1I Table 5-2 (phase assignment of G2), PRN 1..37 (two-tap assignments).
BDS_B1I_G2_TAPS: dict[int, tuple[int, ...]] = {
    1: (1, 3), 2: (1, 4), 3: (1, 5), 4: (1, 6), 5: (1, 8), 6: (1, 9), 7: (1, 10),
    8: (1, 11), 9: (2, 7), 10: (3, 4), 11: (3, 5), 12: (3, 6), 13: (3, 8),
    14: (3, 9), 15: (3, 10), 16: (3, 11), 17: (4, 5), 18: (4, 6), 19: (4, 8),
    20: (4, 9), 21: (4, 10), 22: (4, 11), 23: (5, 6), 24: (5, 8), 25: (5, 9),
    26: (5, 10), 27: (5, 11), 28: (6, 8), 29: (6, 9), 30: (6, 10), 31: (6, 11),
    32: (8, 9), 33: (8, 10), 34: (8, 11), 35: (9, 10), 36: (9, 11), 37: (10, 11),
}


def _lfsr(n_stages: int, feedback: tuple[int, ...], init: list[int], taps: tuple[int, ...],
          length: int) -> np.ndarray:
    """Run a Fibonacci LFSR; return, per clock, the XOR of the listed (1-based) stages.

    ``feedback`` lists the stages XORed into stage 1 at each shift (the exponents of
    the characteristic polynomial), ``init`` the initial content of stages 1..n.
    """
    reg = list(init)
    out = np.empty(length, dtype=np.int8)
    for n in range(length):
        v = 0
        for s in taps:
            v ^= reg[s - 1]
        out[n] = v
        fb = 0
        for s in feedback:
            fb ^= reg[s - 1]
        reg = [fb] + reg[:-1]
    return out


def _to_chips(b: np.ndarray, bits: bool) -> np.ndarray:
    return b.astype(np.int8) if bits else (1 - 2 * b.astype(np.int8)).astype(np.int8)


def gps_ca_code(prn: int, bits: bool = False) -> np.ndarray:
    """GPS L1 C/A code of ``prn`` (1..32), shape (1023,), chips +/-1 (or bits 0/1)."""
    if prn not in GPS_CA_G2_TAPS:
        raise ValueError(f"gps_ca_code: PRN {prn} outside 1..32")
    g1 = _lfsr(10, (3, 10), [1] * 10, (10,), 1023)
    g2 = _lfsr(10, (2, 3, 6, 8, 9, 10), [1] * 10, GPS_CA_G2_TAPS[prn], 1023)
    return _to_chips(g1 ^ g2, bits)


def bds_b1i_code(prn: int, bits: bool = False) -> np.ndarray:
    """BeiDou B1I code of ``prn`` (1..37), shape (2046,), chips +/-1 (or bits 0/1)."""
    if prn not in BDS_B1I_G2_TAPS:
        raise ValueError(f"bds_b1i_code: PRN {prn} outside 1..37")
    init = [0, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0]
    g1 = _lfsr(11, (1, 7, 8, 9, 10, 11), init, (11,), 2046)
    g2 = _lfsr(11, (1, 2, 3, 4, 5, 8, 9, 11), init, BDS_B1I_G2_TAPS[prn], 2046)
    return _to_chips(g1 ^ g2, bits)


def first_chips_octal(code_bits: np.ndarray, n: int = 10) -> int:
    """First ``n`` chips (logic bits, first chip most significant) as an integer.

    IS-GPS-200 Table 3-Ia lists the first 10 C/A chips in octal, e.g. PRN 1 -> 0o1440.
    """
    v = 0
    for b in code_bits[:n]:
        v = (v << 1) | int(b)
    return v


def circular_correlation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Circular cross-correlation r[k] = sum_n a[n] b[(n + k) mod N] of +/-1 chip arrays, (N,)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    r = np.fft.ifft(np.conj(np.fft.fft(a)) * np.fft.fft(b)).real
    return np.rint(r).astype(np.int64)
