"""PRN code generators against the ICDs and Gold-code correlation theory."""
import numpy as np
import pytest

from deepnav.tracking.codes import _lfsr, bds_b1i_code, circular_correlation, first_chips_octal, gps_ca_code

# IS-GPS-200 Table 3-Ia, "First 10 Chips C/A" (octal)
ICD_FIRST10 = {1: 0o1440, 2: 0o1620, 3: 0o1710, 4: 0o1744, 5: 0o1133, 6: 0o1455, 7: 0o1131,
               8: 0o1454, 9: 0o1626, 10: 0o1504, 11: 0o1642, 12: 0o1750, 13: 0o1764,
               14: 0o1772, 15: 0o1775, 16: 0o1776, 17: 0o1156, 18: 0o1467, 19: 0o1633,
               20: 0o1715, 21: 0o1746, 22: 0o1763, 23: 0o1063, 24: 0o1706, 25: 0o1743,
               26: 0o1761, 27: 0o1770, 28: 0o1774, 29: 0o1127, 30: 0o1453, 31: 0o1625,
               32: 0o1712}


@pytest.mark.parametrize("prn", sorted(ICD_FIRST10))
def test_ca_first_10_chips_match_icd(prn):
    assert first_chips_octal(gps_ca_code(prn, bits=True)) == ICD_FIRST10[prn]


@pytest.mark.parametrize("prn", [1, 7, 19, 32])
def test_ca_autocorrelation_is_three_valued(prn):
    c = gps_ca_code(prn)
    assert c.shape == (1023,) and set(np.unique(c)) == {-1, 1}
    r = circular_correlation(c, c)
    assert r[0] == 1023
    assert set(np.unique(r[1:])) <= {-65, -1, 63}
    assert np.sum(c) in (-1, 1)                       # balance of a Gold code


def test_ca_cross_correlation_is_three_valued():
    r = circular_correlation(gps_ca_code(3), gps_ca_code(11))
    assert set(np.unique(r)) <= {-65, -1, 63}


def test_b1i_gold_family_and_truncation():
    init = [0, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0]
    g1 = _lfsr(11, (1, 7, 8, 9, 10, 11), init, (11,), 2047 * 2)
    # maximal-length G1: period 2047, not shorter
    assert np.array_equal(g1[:2047], g1[2047:])
    assert np.sum(1 - 2 * g1[:2047].astype(int)) == -1
    for prn in (1, 10, 37):
        full = _lfsr(11, (1, 2, 3, 4, 5, 8, 9, 11), init,
                     {1: (1, 3), 10: (3, 4), 37: (10, 11)}[prn], 2047) ^ g1[:2047]
        chips = 1 - 2 * full.astype(int)
        r = circular_correlation(chips, chips)
        assert r[0] == 2047 and set(np.unique(r[1:])) <= {-65, -1, 63}
        code = bds_b1i_code(prn)
        assert code.shape == (2046,)
        assert np.array_equal(code, chips[:2046].astype(np.int8))     # truncated by one chip
        assert circular_correlation(code, code)[0] == 2046


def test_bad_prn_raises():
    with pytest.raises(ValueError):
        gps_ca_code(33)
    with pytest.raises(ValueError):
        bds_b1i_code(0)
