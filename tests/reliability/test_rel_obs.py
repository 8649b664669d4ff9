"""RINEX observations: the real GEONET 0759 file (RINEX 2.10, 120 epochs of 30 s, 8-9
GPS satellites) with one epoch line or header field mutated. Refusals go through
``deepnav spp`` (exit 2, one error line naming file and line, nothing written); a
repeated epoch is the one per-record defect: dropped, counted, warned."""
from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

from deepnav.gnss.errors import FormatError
from deepnav.gnss.rinex_obs import ObservationWarning, read_rinex_obs

NAV = "07590920.05n"
OBS = "07590920.05o"


def _epochs(lines):
    """(0-based index of every epoch line, number of lines of its block)."""
    end = next(i for i, ln in enumerate(lines) if "END OF HEADER" in ln)
    pat = re.compile(r"^ \d\d( [ \d]\d){4} [ \d]\d\.\d{7}  \d")
    idx = [i for i in range(end + 1, len(lines)) if pat.match(lines[i])]
    assert len(idx) == 120                               # the file's 120 epochs
    return idx, [b - a for a, b in zip(idx, idx[1:] + [len(lines)])]


def _refused(tmp_path, rel, lines, line, field=None, *words):
    p = rel.write(tmp_path, OBS, lines)
    with pytest.raises(FormatError) as ei:
        read_rinex_obs(p)
    assert ei.value.file == OBS and ei.value.line == line, str(ei.value)
    if field is not None:
        assert ei.value.field == field, str(ei.value)
    code, err, _ = rel.spp_cli(p, rel.need(rel.STATION / NAV), tmp_path / "out")
    rel.assert_refused(code, err, tmp_path / "out", OBS, f"line {line}", *words)


K = 40            # the epoch mutated (0-based)

SECONDS = [("sec-99", "99.0000000"), ("sec-61", "61.0000000"), ("sec-neg", "-1.0000000"),
           ("sec-inf", "       inf"), ("sec-nan", "       nan"), ("sec-1e300", "    1e300")]


@pytest.mark.parametrize("case,text", SECONDS, ids=[c[0] for c in SECONDS])
def test_epoch_second_refused(tmp_path, rel, case, text):
    lines = rel.lines_of(rel.STATION / OBS)
    idx, _ = _epochs(lines)
    i = idx[K]
    lines[i] = lines[i][:15] + text.rjust(11) + lines[i][26:]
    _refused(tmp_path, rel, lines, i + 1, "epoch second")


@pytest.mark.parametrize("flag", ["7", "8", "9"])
def test_undefined_epoch_flag_refused(tmp_path, rel, flag):
    lines = rel.lines_of(rel.STATION / OBS)
    idx, _ = _epochs(lines)
    i = idx[K]
    lines[i] = lines[i][:28] + flag + lines[i][29:]
    _refused(tmp_path, rel, lines, i + 1, "epoch flag", "undefined")


def test_backwards_epoch_refused(tmp_path, rel):
    lines = rel.lines_of(rel.STATION / OBS)
    idx, n = _epochs(lines)
    a, b = idx[K], idx[K + 1]
    blk_a, blk_b = lines[a:a + n[K]], lines[b:b + n[K + 1]]
    lines[a:b + n[K + 1]] = blk_b + blk_a            # swap two consecutive epochs
    _refused(tmp_path, rel, lines, a + 1 + len(blk_b), "epoch", "backwards")


def test_epoch_before_time_of_first_obs_refused(tmp_path, rel):
    lines = rel.lines_of(rel.STATION / OBS)
    idx, _ = _epochs(lines)
    h = next(i for i, ln in enumerate(lines) if "TIME OF FIRST OBS" in ln)
    lines[h] = lines[h][:24] + "     1" + lines[h][30:]          # 00:00 -> 01:00
    _refused(tmp_path, rel, lines, idx[0] + 1, "epoch", "TIME OF FIRST OBS")


@pytest.mark.parametrize("version", ["3.99", "2.12", "1.00", "4.10"])
def test_unsupported_version_refused(tmp_path, rel, version):
    lines = rel.lines_of(rel.STATION / OBS)
    lines[0] = version.rjust(9) + lines[0][9:]
    _refused(tmp_path, rel, lines, 1, "version", "unsupported RINEX version")


@pytest.mark.parametrize("text", ["inf", "nan"])
def test_nonfinite_observation_refused(tmp_path, rel, text):
    lines = rel.lines_of(rel.STATION / OBS)
    idx, _ = _epochs(lines)
    i = idx[K] + 1                                      # first satellite of the epoch
    lines[i] = lines[i][:16] + text.rjust(14) + lines[i][30:]     # its C1
    _refused(tmp_path, rel, lines, i + 1, "C1", "not a finite number")


def test_repeated_epoch_dropped_and_counted(tmp_path, rel):
    lines = rel.lines_of(rel.STATION / OBS)
    idx, n = _epochs(lines)
    a = idx[K]
    blk = lines[a:a + n[K]]
    lines[a + n[K]:a + n[K]] = blk                       # the block written twice
    p = rel.write(tmp_path, OBS, lines)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        o = read_rinex_obs(p)
    ref = read_rinex_obs(rel.STATION / OBS)
    msgs = [str(x.message) for x in w if issubclass(x.category, ObservationWarning)]
    assert msgs == [f"{OBS}: 1 repeated epoch(s) dropped (first at line {a + n[K] + 1}; the first "
                    "occurrence is kept)"]
    assert o.n_epochs == ref.n_epochs == 120
    np.testing.assert_array_equal(o.pseudorange_l1(), ref.pseudorange_l1())
    code, err, out = rel.spp_cli(p, rel.need(rel.STATION / NAV), tmp_path / "out")
    assert code == 0 and "120/120 epochs solved" in out, err
