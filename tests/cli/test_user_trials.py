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
