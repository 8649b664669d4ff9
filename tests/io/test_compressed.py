"""Compressed inputs: gzip, Unix compress (.Z), bzip2, Hatanaka (.crx/.YYd, also
wrapped in .gz/.Z) read exactly like the plain file by every RINEX/SP3/CLK reader;
truncated or corrupt files give one InputError naming the file."""
from __future__ import annotations

import bz2
import gzip
import os
from pathlib import Path

import numpy as np
import pytest

from deepnav.io.compressed import compression_of, open_text
from deepnav.io.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(os.environ.get("DEEPNAV_SHARED_DATA", ROOT.parent / "shared" / "data"))
STATION = DATA / "station-0759-2005-04-02"
ORB = DATA / "orbits-2010-07-01"


def need(p: Path) -> Path:
    if not p.exists():
        pytest.skip(f"shared real data not available: {p}")
    return p


def _z(data: bytes) -> bytes:
    import ncompress
    return ncompress.compress(data)


def _crx(data: bytes) -> bytes:
    import hatanaka
    return hatanaka.rnx2crx(data)


WRAP = {"gz": gzip.compress, "Z": _z, "bz2": bz2.compress}


def test_open_text_plain_and_wrapped(tmp_path):
    text = "line one\nline two\n"
    (tmp_path / "a.txt").write_text(text)
    for ext, fn in WRAP.items():
        p = tmp_path / f"a.txt.{ext}"
        p.write_bytes(fn(text.encode()))
        assert compression_of(p.read_bytes()) == {"gz": "gzip"}.get(ext, ext)
        with open_text(p) as f:
            assert f.read() == text
    # content decides, not the name
    (tmp_path / "misnamed.txt").write_bytes(gzip.compress(text.encode()))
    assert open_text(tmp_path / "misnamed.txt").read() == text


def test_rinex_obs_hatanaka_and_gzip_identical_to_plain(tmp_path):
    from deepnav.gnss.rinex_obs import read_rinex_obs
    src = need(STATION / "07590920.05o")
    raw = src.read_bytes()
    ref = read_rinex_obs(src)
    crx = _crx(raw)
    assert crx[:80].find(b"CRINEX") >= 0 and len(crx) < len(raw)
    files = {"07590920.05d": crx, "07590920.05d.Z": _z(crx), "07590920.05o.gz": gzip.compress(raw),
             "07590920.crx.gz": gzip.compress(crx)}
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
        o = read_rinex_obs(tmp_path / name)
        assert o.sats == ref.sats and o.n_epochs == ref.n_epochs == 120
        np.testing.assert_array_equal(o.sow, ref.sow)
        for c in ref.obs:
            np.testing.assert_array_equal(o.obs[c], ref.obs[c])
            np.testing.assert_array_equal(o.lli[c], ref.lli[c])


@pytest.mark.parametrize("ext", ["gz", "Z"])
def test_nav_sp3_clk_compressed(tmp_path, ext):
    from deepnav.gnss.clock_file import read_clock_file
    from deepnav.gnss.rinex_nav import read_rinex_nav
    from deepnav.gnss.sp3 import read_sp3
    for name, reader in (("brdc1820.10n", read_rinex_nav), ("igs15904.sp3", read_sp3),
                         ("igs15904.clk", read_clock_file)):
        src = need(ORB / name)
        p = tmp_path / f"{name}.{ext}"
        p.write_bytes(WRAP[ext](src.read_bytes()))
        a, b = reader(src), reader(p)
        if name.endswith("n"):
            np.testing.assert_array_equal(a.sqrt_a, b.sqrt_a)
            np.testing.assert_array_equal(a.af0, b.af0)
        elif name.endswith("sp3"):
            np.testing.assert_array_equal(a.pos_e, b.pos_e)
        else:
            assert a.satellites() == b.satellites()
            s = a.satellites()[0]
            np.testing.assert_array_equal(a.interpolate(s, 1590, np.array([345600.0 + 30]))[0],
                                          b.interpolate(s, 1590, np.array([345600.0 + 30]))[0])


@pytest.mark.parametrize("kind", ["gz", "Z", "bz2", "crx", "crx.gz"])
def test_truncated_compressed_file_is_one_clear_error(tmp_path, kind):
    from deepnav.gnss.rinex_obs import read_rinex_obs
    raw = need(STATION / "07590920.05o").read_bytes()
    data = {"gz": lambda: gzip.compress(raw), "Z": lambda: _z(raw), "bz2": lambda: bz2.compress(raw),
            "crx": lambda: _crx(raw), "crx.gz": lambda: gzip.compress(_crx(raw))}[kind]()
    p = tmp_path / f"obs.{kind}"
    p.write_bytes(data[: len(data) // 2])
    with pytest.raises((InputError, ValueError)) as ei:
        read_rinex_obs(p)
    msg = str(ei.value)
    assert msg.startswith(f"obs.{kind}") and "\n" not in msg
    if kind in ("gz", "bz2", "crx.gz"):
        # formats with an end marker / CRC: the decompressor itself refuses, naming the layer
        assert isinstance(ei.value, InputError) and "truncated or corrupt" in msg
    # .Z (LZW) has no end marker or checksum and a cut compact RINEX may end on a record
    # boundary: the partial text then reaches the reader, which names file and line


def test_cli_spp_on_truncated_gzip_exit_2(tmp_path):
    from typer.testing import CliRunner

    from deepnav.cli.spp import app
    raw = need(STATION / "07590920.05o").read_bytes()
    p = tmp_path / "obs.05o.gz"
    p.write_bytes(gzip.compress(raw)[:5000])
    out = tmp_path / "out"
    r = CliRunner().invoke(app, [str(p), str(STATION / "07590920.05n"), "-o", str(out)])
    assert r.exit_code == 2
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: obs.05o.gz: truncated or corrupt gzip")
    assert not out.exists()


def test_read_text_is_open_text_read(tmp_path):
    """read_text (what the readers use) returns open_text(...).read(), CR LF kept."""
    import gzip

    from deepnav.io.compressed import read_text
    text = "line 1\r\nline 2\n\xe9 not ascii\n"
    p = tmp_path / "a.txt"
    p.write_bytes(text.encode("latin-1"))
    g = tmp_path / "a.txt.gz"
    g.write_bytes(gzip.compress(text.encode("latin-1")))
    for f in (p, g):
        assert read_text(f) == open_text(f).read()
        assert read_text(f).splitlines() == open_text(f).read().splitlines()
