"""Bit-field helpers shared by the navigation-message decoders.

A message is held as a Python ``int`` of ``n`` bits, bit 1 (ICD numbering, 1-based)
being the most significant. :func:`bits` / :func:`sbits` read an unsigned / two's
complement field, :func:`bits2` a field split over two places (MSB part first).
"""
from __future__ import annotations

#: pi as the GPS, Galileo and BeiDou ICDs define it for semicircle conversion
ICD_PI = 3.1415926535898


def bits(x: int, n: int, start: int, length: int) -> int:
    """Unsigned field of ``length`` bits starting at 1-based bit ``start`` of an ``n``-bit word."""
    return (x >> (n - start - length + 1)) & ((1 << length) - 1)


def signed(v: int, length: int) -> int:
    """Two's complement value of a ``length``-bit unsigned ``v``."""
    return v - (1 << length) if v >> (length - 1) else v


def sbits(x: int, n: int, start: int, length: int) -> int:
    return signed(bits(x, n, start, length), length)


def bits2(x: int, n: int, s1: int, l1: int, s2: int, l2: int, sign: bool = False) -> int:
    """Field made of ``l1`` MSBs at ``s1`` and ``l2`` LSBs at ``s2`` (1-based)."""
    v = (bits(x, n, s1, l1) << l2) | bits(x, n, s2, l2)
    return signed(v, l1 + l2) if sign else v


def join_words(words, width: int) -> int:
    """Concatenate words (each ``width`` bits, first = most significant) into one int."""
    x = 0
    for w in words:
        x = (x << width) | (int(w) & ((1 << width) - 1))
    return x


def _crc24q_table():
    poly = 0x1864CFB
    tab = []
    for i in range(256):
        c = i << 16
        for _ in range(8):
            c <<= 1
            if c & 0x1000000:
                c ^= poly
        tab.append(c & 0xFFFFFF)
    return tuple(tab)


_CRC24Q = _crc24q_table()


def crc24q(data: bytes) -> int:
    """CRC-24Q (polynomial 0x1864CFB, initial value 0, no reflection), as used by the
    Galileo I/NAV pages (Galileo OS SIS ICD 4.3.2.3) and RTCM 3."""
    crc = 0
    for b in data:
        crc = ((crc << 8) & 0xFFFFFF) ^ _CRC24Q[((crc >> 16) ^ b) & 0xFF]
    return crc


def crc24q_bits(x: int, n: int) -> int:
    """CRC-24Q of the ``n``-bit message ``x`` (left-padded with zeros to whole bytes;
    leading zeros do not change a CRC with zero initial value)."""
    nb = (n + 7) // 8
    return crc24q(x.to_bytes(nb, "big"))
