"""A new user's trials of ``deepnav spp`` on the shared real files (helper H16).

Each case is what a user typing the documented command gets wrong: the answer must be one
``error:``/``warning:`` line naming the file, exit code 2, nothing written, no traceback.
Skips when ../shared/data is absent."""
import gzip
from pathlib import Path

import pytest
from typer.testing import CliRunner

from deepnav.cli.main import app

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"


def data_path(*parts):
    p = DATA.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"real test data not available: {p} (expected ../shared/data beside the project)")
    return p

runner = CliRunner()


def _lines(r):
    return [ln for ln in r.output.splitlines() if ln.strip()]


def test_navigation_file_alone_is_named_as_such(tmp_path):
    """`deepnav spp brdc1820.10n -o OUT` (the orbits folder has no observation file): the
    message must say the file is not an observation file, not that the observation file
    needs a navigation file (it used to)."""
    nav = data_path("orbits-2010-07-01", "brdc1820.10n")
    out = tmp_path / "o"
    r = runner.invoke(app, ["spp", str(nav), "-o", str(out), "--no-plots"])
    assert r.exit_code == 2
    assert "Traceback" not in r.output
    lines = _lines(r)
    assert len(lines) == 1, lines
    assert lines[0].startswith("error: brdc1820.10n, line 1") and "not an observation file" in lines[0]
    assert not out.exists()


def test_observation_file_alone_still_asks_for_nav(tmp_path):
    obs = data_path("station-0759-2005-04-02", "07590920.05o")
    out = tmp_path / "o"
    r = runner.invoke(app, ["spp", str(obs), "-o", str(out), "--no-plots"])
    assert r.exit_code == 2
    assert _lines(r) == ["error: 07590920.05o: a RINEX observation file needs a navigation "
                         "file (NAV argument)"]
    assert not out.exists()


def test_wrong_day_nav_warning_is_one_line(tmp_path):
    """0759 (2005) with the 2010 broadcast file: the ephemeris screening warning about a bad
    2010 record is one ``warning:`` line (not Python's two-line warning with the source
    path), then the coverage error; exit 2, nothing written."""
    obs = data_path("station-0759-2005-04-02", "07590920.05o")
    nav = data_path("orbits-2010-07-01", "brdc1820.10n")
    out = tmp_path / "o"
    r = runner.invoke(app, ["spp", str(obs), str(nav), "-o", str(out), "--no-plots"])
    assert r.exit_code == 2
    lines = _lines(r)
    assert "Traceback" not in r.output and "rinex_nav.py" not in r.output
    assert all(ln.startswith(("warning: ", "error: ")) for ln in lines), lines
    assert sum(ln.startswith("error: ") for ln in lines) == 1
    assert any(ln.startswith("warning: G01 record") and "excluded" in ln for ln in lines), lines
    assert "no ephemeris covers the observation epochs" in lines[-1]
    assert not out.exists()


def test_truncated_gzip_copy(tmp_path):
    """A gzip copy of 0759 cut in half: one error naming the file, nothing written."""
    obs = data_path("station-0759-2005-04-02", "07590920.05o")
    nav = data_path("station-0759-2005-04-02", "07590920.05n")
    gz = gzip.compress(obs.read_bytes())
    bad = tmp_path / "cut.05o.gz"
    bad.write_bytes(gz[: len(gz) // 2])
    out = tmp_path / "o"
    r = runner.invoke(app, ["spp", str(bad), str(nav), "-o", str(out), "--no-plots"])
    assert r.exit_code == 2
    lines = _lines(r)
    assert len(lines) == 1 and lines[0].startswith("error: cut.05o.gz: truncated or corrupt gzip")
    assert not out.exists()


def test_damaged_ubx_log_is_said_once(tmp_path):
    """The u-blox log with 2000 bytes overwritten at random (seeded): most RAWX frames (2-3
    kB each) fail their checksum and are skipped; the run still solves what is left but
    says so in one ``warning:`` line (before: only "30/30 epochs solved"). The intact log
    gives no such line."""
    import numpy as np
    ubx = data_path("ubx-2025-08-28", "gnss_1730.ubx")
    raw = bytearray(ubx.read_bytes())
    rng = np.random.default_rng(3)
    for i in rng.choice(len(raw), 2000, replace=False):
        raw[int(i)] = int(rng.integers(256))
    bad = tmp_path / "noisy.ubx"
    bad.write_bytes(bytes(raw))
    r = runner.invoke(app, ["spp", str(bad), "-o", str(tmp_path / "o"), "--no-plots", "--freq", "single"])
    assert r.exit_code == 0, r.output
    lines = _lines(r)
    warn = [ln for ln in lines if ln.startswith("warning: ")]
    assert len(warn) == 1 and warn[0].startswith("warning: noisy.ubx: damaged UBX log: ")
    assert "with a bad checksum skipped" in warn[0] and "RXM-RAWX epoch(s) kept" in warn[0]
    n_kept = int(warn[0].split("; ")[-1].split()[0])
    assert 0 < n_kept < 536
    assert f"{n_kept}/{n_kept} epochs solved" in r.output
    r2 = runner.invoke(app, ["spp", str(ubx), "-o", str(tmp_path / "o2"), "--no-plots", "--freq", "single"])
    assert r2.exit_code == 0 and "warning:" not in r2.output and "536/536 epochs solved" in r2.output


def test_truncated_ubx_log_is_said_once(tmp_path):
    ubx = data_path("ubx-2025-08-28", "gnss_1730.ubx")
    cut = tmp_path / "cut.ubx"
    cut.write_bytes(ubx.read_bytes()[:700000])
    r = runner.invoke(app, ["spp", str(cut), "-o", str(tmp_path / "o"), "--no-plots", "--freq", "single"])
    assert r.exit_code == 0, r.output
    warn = [ln for ln in _lines(r) if ln.startswith("warning: ")]
    assert len(warn) == 1 and "the file ends inside a frame" in warn[0]
