"""SP3 and RINEX clock: the real IGS final igs15904.sp3 (96 epochs, 32 GPS) and
igs15904.clk with one line mutated. Every defect is a FormatError naming file, line
and field, except an exact repeat (epoch block, record, clock sample), which is
dropped and leaves every interpolated value as in the original file."""
from __future__ import annotations

import numpy as np
import pytest

from deepnav.gnss.clock_file import read_clock_file
from deepnav.gnss.errors import FormatError
from deepnav.gnss.sp3 import read_sp3

SP3 = "igs15904.sp3"
CLK = "igs15904.clk"
WEEK, DAY0 = 1590, 345600.0


def _sp3(rel):
    lines = rel.lines_of(rel.ORBITS / SP3)
    ep = [i for i, ln in enumerate(lines) if ln.startswith("*")]
    return lines, ep


def _p_line(lines, e0, sat):
    return next(i for i in range(e0 + 1, e0 + 40) if lines[i].startswith("P" + sat))


def _refused(read, p, line, field, *words):
    with pytest.raises(FormatError) as ei:
        read(p)
    e = ei.value
    assert (e.file, e.line) == (p.name, line), str(e)
    if field is not None:
        assert e.field == field, str(e)
    for w in words:
        assert w in str(e), (w, str(e))
    assert str(e).startswith(f"{p.name}, line {line}")


# (case, column slice start, end, text, field, words)
SP3_VALUES = [
    ("x-nan", 4, 18, "nan", "x", "not a finite number"),
    ("y-inf", 18, 32, "inf", "y", "not a finite number"),
    ("z-minus-inf", 32, 46, "-inf", "z", "not a finite number"),
    ("z-1e300", 32, 46, "1e300", "x", "from the geocentre"),
    ("x-inside-earth", 4, 46, "100.0".rjust(14) + "0.000001".rjust(14) + "0.0".rjust(14), "x",
     "from the geocentre"),
    ("clock-nan", 46, 60, "nan", "clock", "not a finite number"),
    ("clock-inf", 46, 60, "inf", "clock", "not a finite number"),
    ("clock-5e5us", 46, 60, "500000.000000", "clock", "beyond"),
]


@pytest.mark.parametrize("case,a,b,text,field,word", SP3_VALUES, ids=[c[0] for c in SP3_VALUES])
def test_sp3_value_refused(tmp_path, rel, case, a, b, text, field, word):
    lines, ep = _sp3(rel)
    i = _p_line(lines, ep[10], "G05")
    lines[i] = lines[i][:a] + text.rjust(b - a) + lines[i][b:]
    _refused(read_sp3, rel.write(tmp_path, SP3, lines), i + 1, field, word)


@pytest.mark.parametrize("sat,word", [("G99", "PRN outside"), ("G00", "PRN outside"),
                                      ("G34", "not in the header")])
def test_sp3_satellite_refused(tmp_path, rel, sat, word):
    lines, ep = _sp3(rel)
    i = _p_line(lines, ep[10], "G05")
    lines[i] = "P" + sat + lines[i][4:]
    _refused(read_sp3, rel.write(tmp_path, SP3, lines), i + 1, "satellite", word)


def _same_as_original(rel, p):
    ref, got = read_sp3(rel.ORBITS / SP3), read_sp3(p)
    assert got.sats == ref.sats and len(got.sow) == len(ref.sow) == 96
    t = DAY0 + np.arange(3600.0, 80000.0, 777.0)
    for s in ref.sats:
        a, ca = ref.interpolate(s, WEEK, t)
        b, cb = got.interpolate(s, WEEK, t)
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(ca, cb)


def test_sp3_exact_repeated_epoch_block_dropped(tmp_path, rel):
    lines, ep = _sp3(rel)
    blk = lines[ep[10]:ep[11]]
    lines[ep[11]:ep[11]] = blk
    _same_as_original(rel, rel.write(tmp_path, SP3, lines))


def test_sp3_exact_repeated_record_dropped(tmp_path, rel):
    lines, ep = _sp3(rel)
    i = _p_line(lines, ep[10], "G05")
    lines.insert(i + 1, lines[i])
    _same_as_original(rel, rel.write(tmp_path, SP3, lines))


def test_sp3_conflicting_repeated_epoch_block_refused(tmp_path, rel):
    lines, ep = _sp3(rel)
    blk = lines[ep[10]:ep[11]]
    k = next(j for j, ln in enumerate(blk) if ln.startswith("PG05"))
    blk[k] = blk[k][:4] + f"{float(blk[k][4:18]) + 0.001:14.6f}" + blk[k][18:]   # 1 m off
    lines[ep[11]:ep[11]] = blk
    line = ep[11] + k + 1
    _refused(read_sp3, rel.write(tmp_path, SP3, lines), line, "G05",
             "conflicting repeated record", f"line {_p_line(lines, ep[10], 'G05') + 1}")


def test_sp3_backwards_epoch_refused(tmp_path, rel):
    lines, ep = _sp3(rel)
    lines[ep[12]] = "*  2010  7  1  2 40  0.00000000"        # after 02:45
    _refused(read_sp3, rel.write(tmp_path, SP3, lines), ep[12] + 1, "epoch", "backwards")


def test_sp3_epoch_second_refused(tmp_path, rel):
    lines, ep = _sp3(rel)
    lines[ep[12]] = lines[ep[12]][:20] + "99.00000000"
    _refused(read_sp3, rel.write(tmp_path, SP3, lines), ep[12] + 1, "epoch second")


def test_sp3_truncated_refused(tmp_path, rel):
    lines, ep = _sp3(rel)
    cut = lines[:ep[50] + 5]                                  # ends inside an epoch, no EOF
    _refused(read_sp3, rel.write(tmp_path, SP3, cut), len(cut), "EOF", "truncated")
    cut[-1] = cut[-1][:30]                                    # and its last line cut short
    _refused(read_sp3, rel.write(tmp_path, SP3, cut), len(cut), "record", "too short")
    cut[-1] = cut[-1][:2]                                     # 'PG': the IndexError case
    _refused(read_sp3, rel.write(tmp_path, SP3, cut), len(cut), "record", "too short")


# ------------------------------------------------------------------ clock files
def _clk(rel):
    lines = rel.lines_of(rel.ORBITS / CLK)
    i = next(k for k, ln in enumerate(lines) if ln.startswith("AS G05  2010 07 01 00 10"))
    return lines, i


def _bias(line, value):
    tok = line.split()
    return line.replace(tok[9], value, 1)


def test_clk_conflicting_repeated_epoch_refused(tmp_path, rel):
    lines, i = _clk(rel)
    b = float(lines[i].split()[9])
    lines.insert(i + 1, _bias(lines[i], f"{b + 0.5e-3:.12e}"))   # 0.5 ms apart
    _refused(read_clock_file, rel.write(tmp_path, CLK, lines), i + 2, "clock bias",
             "conflicting repeated epoch", f"line {i + 1} gives")


def test_clk_exact_repeated_epoch_dropped(tmp_path, rel):
    lines, i = _clk(rel)
    lines.insert(i + 1, lines[i])
    got = read_clock_file(rel.write(tmp_path, CLK, lines))
    ref = read_clock_file(rel.ORBITS / CLK)
    t = DAY0 + np.arange(0.0, 3600.0, 37.0)
    for s in ref.satellites():
        np.testing.assert_array_equal(got.clk[s][1], ref.clk[s][1])
        np.testing.assert_array_equal(got.interpolate(s, WEEK, t), ref.interpolate(s, WEEK, t))


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "1.0e+00", "1e300"])
def test_clk_bias_refused(tmp_path, rel, value):
    lines, i = _clk(rel)
    lines[i] = _bias(lines[i], value)
    _refused(read_clock_file, rel.write(tmp_path, CLK, lines), i + 1, "clock bias")


@pytest.mark.parametrize("sat", ["G99", "G00", "E40"])
def test_clk_prn_refused(tmp_path, rel, sat):
    lines, i = _clk(rel)
    lines[i] = lines[i].replace("G05", sat, 1)
    _refused(read_clock_file, rel.write(tmp_path, CLK, lines), i + 1, "satellite", "PRN outside")


def test_clk_epoch_second_refused(tmp_path, rel):
    lines, i = _clk(rel)
    lines[i] = lines[i].replace(" 0.000000 ", "99.000000 ", 1)
    _refused(read_clock_file, rel.write(tmp_path, CLK, lines), i + 1, "epoch")
