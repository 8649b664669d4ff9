"""Carrier phase ``L`` and its loss-of-lock indicator through the RINEX reader (issue 20):
RINEX 4 files, LLI bits kept per cell, an LLI that is not blank or 0-7 refused with one
FormatError naming file, line and code."""
from __future__ import annotations

import numpy as np
import pytest

from deepnav.gnss.errors import FormatError
from deepnav.gnss.rinex_obs import read_rinex_obs


def _h(text: str, label: str) -> str:
    return f"{text:<60}{label}"


def _o(v=None, lli=" ", ssi=" "):
    return " " * 16 if v is None else f"{v:14.3f}{lli}{ssi}"


def _rinex(version="4.01", lli1="1"):
    lines = [
        _h(f"     {version}           OBSERVATION DATA    M", "RINEX VERSION / TYPE"),
        _h("MARK4", "MARKER NAME"),
        _h("G    4 C1C L1C D1C S1C", "SYS / # / OBS TYPES"),
        _h("E    4 C1C L1C D1C S1C", "SYS / # / OBS TYPES"),
        _h("     1.000", "INTERVAL"),
        _h("  2023     3    14     0     0    0.0000000     GPS", "TIME OF FIRST OBS"),
        _h("", "END OF HEADER"),
    ]
    for e in range(3):
        lines.append(f"> 2023 03 14 00 00{float(e):11.7f}  0{2:3d}")
        lli = lli1 if e == 1 else "0"
        lines.append("G05" + _o(2.1e7 + e) + _o(1.1e8 + 500.0 * e, lli, "7") + _o(-500.0) + _o(45.0))
        lines.append("E11" + _o(2.3e7) + _o(1.2e8, "2" if e == 0 else " ", "6") + _o(None) + _o(40.0))
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("version", ["4.00", "4.01", "4.02"])
def test_rinex4_phase_and_lli(tmp_path, version):
    p = tmp_path / "TEST00XXX_R_20230730000_01H_01S_MO.rnx"
    p.write_text(_rinex(version))
    o = read_rinex_obs(p)
    assert o.version == float(version) and o.n_epochs == 3
    g, e = o.sat_index("G05"), o.sat_index("E11")
    np.testing.assert_array_equal(o.obs["L1C"][:, g], [1.1e8, 1.1e8 + 500.0, 1.1e8 + 1000.0])
    np.testing.assert_array_equal(o.lli["L1C"][:, g], [0, 1, 0])
    np.testing.assert_array_equal(o.lli["L1C"][:, e], [2, -1, -1])
    assert o.ssi["L1C"][0, e] == 6 and np.isnan(o.obs["D1C"][0, e])


@pytest.mark.parametrize("bad", ["8", "x"])
def test_lli_out_of_range_named(tmp_path, bad):
    p = tmp_path / "bad.rnx"
    p.write_text(_rinex("3.04", lli1=bad))
    with pytest.raises(FormatError) as ei:
        read_rinex_obs(p)
    err = ei.value
    assert err.field == "L1C" and "loss-of-lock indicator" in str(err) and repr(bad) in str(err)
    assert p.read_text().splitlines()[err.line - 1].startswith("G05")
    assert str(err).startswith("bad.rnx, line ")
