"""u-blox RXM-RAWX epochs with valid checksums but impossible content (issue 21 items 3-4),
on the real gnss_1730.ubx (536 epochs): an epoch stamped 10 s back (before: solved at exit 0,
one position 6.9 km off, "536/536 epochs solved"), 10 s ahead, or repeated is dropped and
counted with its byte offset on one ``warning:`` line, and the other 535 solutions are those
of the clean log; NaN pseudoranges flagged valid are counted on the same line."""
from __future__ import annotations

import struct
import warnings
from pathlib import Path

import numpy as np
import pytest

RAWX = b"\x02\x15"


def ubx_path(rel) -> Path:
    return rel.need((rel.DATA / "ubx-2025-08-28" / "gnss_1730.ubx").resolve())


def frames(data: bytes) -> list[tuple[int, int]]:
    """(start, end) of every checksum-valid UBX frame, in file order (NMEA etc. skipped)."""
    from pyubx2 import calc_checksum
    out, i, n = [], 0, len(data)
    while True:
        i = data.find(b"\xb5\x62", i)
        if i < 0 or i + 8 > n:
            return out
        ln = struct.unpack_from("<H", data, i + 4)[0]
        e = i + 8 + ln
        if e <= n and calc_checksum(data[i + 2:e - 2]) == data[e - 2:e]:
            out.append((i, e))
            i = e
        else:
            i += 1


def rawx_frames(data: bytes) -> list[tuple[int, int]]:
    return [(s, e) for s, e in frames(data) if data[s + 2:s + 4] == RAWX]


def refit(frame: bytearray) -> bytes:
    """The frame with its checksum recomputed."""
    from pyubx2 import calc_checksum
    frame[-2:] = calc_checksum(bytes(frame[2:-2]))
    return bytes(frame)


def shift_tow(data: bytes, k: int, dt: float) -> tuple[bytes, int]:
    """The log with RAWX epoch ``k``'s rcvTow moved by ``dt`` s (valid checksum); its offset."""
    s, e = rawx_frames(data)[k]
    f = bytearray(data[s:e])
    tow, = struct.unpack_from("<d", f, 6)
    struct.pack_into("<d", f, 6, tow + dt)
    return data[:s] + refit(f) + data[e:], s


def spp(path: Path, out: Path):
    """``deepnav spp LOG -o OUT`` with the log's own ephemerides: (exit, stderr lines, stdout)."""
    from typer.testing import CliRunner

    from deepnav.cli.spp import app
    r = CliRunner().invoke(app, [str(path), "-o", str(out), "--no-plots"])
    return r.exit_code, [ln for ln in r.stderr.splitlines() if ln.strip()], r.stdout


def solutions(out: Path) -> dict:
    import pyarrow.parquet as pq
    t = pq.read_table(out / "spp.parquet").to_pydict()
    return {round(float(s), 3): np.array([x, y, z]) for s, x, y, z in zip(t["sow_s"], t["x_m"], t["y_m"], t["z_m"])}


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    from types import SimpleNamespace

    from .conftest import DATA, need
    p = need((DATA / "ubx-2025-08-28" / "gnss_1730.ubx").resolve())
    out = tmp_path_factory.mktemp("ubx_clean") / "out"
    code, err, _ = spp(p, out)
    assert code == 0, err
    return SimpleNamespace(path=p, data=p.read_bytes(), sol=solutions(out))


def _same_elsewhere(sol, ref, n_expected):
    assert len(sol) == n_expected
    for t, r in sol.items():
        assert t in ref, t
        assert np.linalg.norm(r - ref[t]) < 1e-6, (t, r - ref[t])


@pytest.mark.parametrize("dt,word", [(-10.0, "9.750 s before the previous epoch"),
                                     (10.0, "after the next epoch"),
                                     (-0.25, "same receiver time"), (1e300, "after the next epoch"),
                                     (float("nan"), "not finite")])
def test_rawx_epoch_out_of_order_dropped(tmp_path, clean, dt, word):
    bad, off = shift_tow(clean.data, 200, dt)
    p = tmp_path / "walk.ubx"
    p.write_bytes(bad)
    code, err, out = spp(p, tmp_path / "out")
    assert code == 0, err
    w = [ln for ln in err if ln.startswith("warning:")]
    assert len(w) == 1 and "walk.ubx" in w[0] and "1 RXM-RAWX epoch(s) dropped" in w[0], err
    assert f"byte {off}" in w[0] and word in w[0], w[0]
    assert "535/535 epochs solved" in out
    _same_elsewhere(solutions(tmp_path / "out"), clean.sol, 535)


def test_rawx_repeated_frame_dropped(tmp_path, clean):
    s, e = rawx_frames(clean.data)[300]
    p = tmp_path / "walk.ubx"
    p.write_bytes(clean.data[:e] + clean.data[s:e] + clean.data[e:])
    code, err, out = spp(p, tmp_path / "out")
    assert code == 0, err
    assert any("1 RXM-RAWX epoch(s) dropped" in ln and f"byte {e}:" in ln for ln in err), err
    assert "536/536 epochs solved" in out
    _same_elsewhere(solutions(tmp_path / "out"), clean.sol, 536)


def test_rawx_nan_pseudoranges_counted(tmp_path, clean):
    """Every pseudorange of epoch 100 set to NaN (prValid kept): counted. The clean log gives
    no screening remark at all (no false alarm)."""
    from deepnav.gnss.ubx import read_ubx
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        log = read_ubx(clean.path)
    assert log.obs.n_epochs == 536 and "epochs_dropped" not in log.stats and "non_finite" not in log.stats
    data = clean.data
    s, e = rawx_frames(data)[100]
    f = bytearray(data[s:e])
    nmeas = f[6 + 11]
    for j in range(nmeas):
        struct.pack_into("<d", f, 6 + 16 + 32 * j, float("nan"))
    n_valid = sum(f[6 + 16 + 32 * j + 30] & 1 for j in range(nmeas))
    p = tmp_path / "walk.ubx"
    p.write_bytes(data[:s] + refit(f) + data[e:])
    code, err, out = spp(p, tmp_path / "out")
    assert code == 0, err
    w = [ln for ln in err if ln.startswith("warning:")]
    assert len(w) == 1 and f"{n_valid} pseudorange" in w[0] and f"byte {s}" in w[0], err

