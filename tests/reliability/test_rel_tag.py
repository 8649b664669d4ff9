"""RTKLIB ``.tag`` time tags (issue 21 items 1 and 8): the real drive-0708 tag cut short (to half
its records, to 5 records) is refused by the tag reader at its last record, naming the tag file,
exit 2, nothing written; before, the half tag ran at exit 0 with a 2.2 % fast IMU clock (81 m
mean outage error) and the 5-record one leaked ``ValueError:`` naming the config. The full tag
still fits at +13 ppm."""
from __future__ import annotations

from pathlib import Path

import pytest

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "process_drive_0708.toml"
PREFIX = 76


def _drive(rel):
    d = (rel.DATA / "drive-0708").resolve()
    for n in ("imu_1934.csv", "imu_1934.csv.tag", "gnss_1934_sf.pos"):
        rel.need(d / n)
    return d


def _cut_tag(tmp_path, d, n_records=None, frac=None, name="drive_cut.tag"):
    b = (d / "imu_1934.csv.tag").read_bytes()
    n = (len(b) - PREFIX) // 8
    k = n_records if n_records is not None else int(n * frac)
    p = tmp_path / name
    p.write_bytes(b[:PREFIX + 8 * k])
    return p, k


def _config(tmp_path, d, tag: Path, name="drive_cut.toml"):
    txt = EXAMPLE.read_text().replace('"../../shared/data/drive-0708/', f'"{d}/')
    txt = txt.replace('[imu]\n', f'[imu]\ntag = "{tag}"\n', 1)
    p = tmp_path / name
    p.write_text(txt)
    return p


def _process(cfg, out, capsys):
    from deepnav.cli.process import process_command
    code = process_command(cfg, out)
    return code, [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]


def test_half_tag_refused_at_its_last_record(tmp_path, rel, capsys):
    d = _drive(rel)
    tag, k = _cut_tag(tmp_path, d, frac=0.5)
    code, err = _process(_config(tmp_path, d, tag), tmp_path / "out", capsys)
    rel.assert_refused(code, err, tmp_path / "out", "drive_cut.tag", f"record {k - 1}", "truncated",
                       "imu_1934.csv")
    assert "drive_cut.toml" not in err[0] and "Error:" not in err[0]


def test_tag_of_5_records_names_the_tag(tmp_path, rel, capsys):
    d = _drive(rel)
    tag, _ = _cut_tag(tmp_path, d, n_records=5, name="drive_tag5.tag")
    code, err = _process(_config(tmp_path, d, tag, "drive_tag5.toml"), tmp_path / "out", capsys)
    rel.assert_refused(code, err, tmp_path / "out", "drive_tag5.tag", "record 4")
    assert "drive_tag5.toml" not in err[0] and "ValueError" not in err[0]


def test_cut_tag_of_crlf_stream_refused_by_the_rate_bound(tmp_path, rel):
    """97 % of the records: the last offset then lies just below the LF file's size (within
    its 1 % tail), so the offsets are read as LF offsets although they count the removed CRs;
    only the fitted clock rate (about -2 %, bound 1000 ppm) shows the fault."""
    from deepnav.io.errors import InputError
    from deepnav.io.timetag import stamp_stream_lines
    d = _drive(rel)
    tag, _ = _cut_tag(tmp_path, d, frac=0.97)
    with pytest.raises(InputError) as ei:
        stamp_stream_lines(d / "imu_1934.csv", tag, 6)
    assert ei.value.file == tag.name and "ppm" in str(ei.value) and "1000 ppm" in str(ei.value)


def test_full_tag_and_a_nearly_full_one_still_fit(tmp_path, rel):
    from deepnav.io.timetag import stamp_stream_lines
    d = _drive(rel)
    fit, info = stamp_stream_lines(d / "imu_1934.csv", d / "imu_1934.csv.tag", 6)
    assert abs(fit.as_dict()["rate_ppm"] - 13.17) < 0.05 and info["crlf_restored"]
    tag, _ = _cut_tag(tmp_path, d, frac=0.995)        # 0.5 % uncovered: within the 1 % tail
    fit2, _ = stamp_stream_lines(d / "imu_1934.csv", tag, 6)
    assert abs(fit2.as_dict()["rate_ppm"] - fit.as_dict()["rate_ppm"]) < 0.1
    assert abs(fit2(600.0) - fit(600.0)) < 1e-3


def test_too_few_stamped_lines_names_the_tag(tmp_path):
    """A short stream fully covered by its tag but with 8 lines: fewer than 10 pairs."""
    import struct

    from deepnav.io.errors import InputError
    from deepnav.io.timetag import GPST_UNIX_OFFSET, stamp_stream_lines
    lines = [f"0.1,0,1,0,0,0,{1000 + 10 * i}\n".encode() for i in range(8)]
    csv = tmp_path / "short.csv"
    csv.write_bytes(b"".join(lines))
    tag = tmp_path / "short.csv.tag"
    off = 0
    with open(tag, "wb") as f:
        f.write(b"TIMETAG RTKLIB demo5".ljust(60, b"\0") + struct.pack("<I", 0)
                + struct.pack("<Id", GPST_UNIX_OFFSET + 1_400_000_000, 0.0))
        for i, ln in enumerate(lines):
            off += len(ln)
            f.write(struct.pack("<II", 10 * i + 15, off))
    with pytest.raises(InputError) as ei:
        stamp_stream_lines(csv, tag, 6)
    assert ei.value.file == "short.csv.tag" and "only 8 stamped lines" in str(ei.value)
