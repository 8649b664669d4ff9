"""RINEX clock and observation coverage (issue 21 item 10): a clock file cut inside its last
epoch (before: some satellites kept one sample fewer without a word) gives one warning naming
file and line; a header-only clock file is refused (the SP3 reader refuses the same; before:
0 satellites); a satellite G99 in an observation epoch is refused at its line (before:
ignored silently)."""
from __future__ import annotations

import warnings

import pytest

from deepnav.gnss.clock_file import ClockFileWarning, read_clock_file
from deepnav.gnss.errors import FormatError
from deepnav.gnss.rinex_obs import read_rinex_obs


def test_clock_cut_inside_last_epoch_warns(tmp_path, rel):
    lines = rel.lines_of(rel.ORBITS / "igs15904.clk")
    last = max(i for i, ln in enumerate(lines) if ln.startswith("AS "))
    cut = last - 12                                  # 12 satellites short of the last epoch
    p = rel.write(tmp_path, "cut.clk", lines[:cut + 1])
    with pytest.warns(ClockFileWarning, match=rf"cut.clk: line {cut + 1}: the last epoch holds 18 satellites, "
                                              r"the one before 30"):
        c = read_clock_file(p)
    ref = read_clock_file(rel.ORBITS / "igs15904.clk")
    assert sum(len(v[0]) for v in c.clk.values()) == sum(len(v[0]) for v in ref.clk.values()) - 12


def test_clock_header_only_refused(tmp_path, rel):
    lines = rel.lines_of(rel.ORBITS / "igs15904.clk")
    end = next(i for i, ln in enumerate(lines) if "END OF HEADER" in ln)
    p = rel.write(tmp_path, "head.clk", lines[:end + 1])
    with pytest.raises(FormatError) as ei:
        read_clock_file(p)
    assert ei.value.file == "head.clk" and "no satellite clock (AS) record" in str(ei.value)


def test_full_clock_file_no_warning(rel):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c = read_clock_file(rel.ORBITS / "igs15904.clk")
    assert len(c.clk) == 30
    p = rel.DATA / "rinex-nav-examples" / "multi-gnss-2023-03-14" / "COD0OPSRAP_20230730000_01D_30S_CLK.CLK"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert len(read_clock_file(rel.need(p.resolve())).clk) > 30


def test_obs_satellite_g99_refused(tmp_path, rel):
    lines = rel.lines_of(rel.STATION / "07590920.05o")
    end = next(i for i, ln in enumerate(lines) if "END OF HEADER" in ln)
    i = end + 1                                      # first epoch line: satellites from column 32
    k = lines[i].index("G", 32)
    lines[i] = lines[i][:k] + "G99" + lines[i][k + 3:]
    p = rel.write(tmp_path, "g99.05o", lines)
    with pytest.raises(FormatError) as ei:
        read_rinex_obs(p)
    assert (ei.value.file, ei.value.line) == ("g99.05o", i + 1) and "G99" in str(ei.value)
