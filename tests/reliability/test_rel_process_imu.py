"""``deepnav process`` on damaged IMU logs (issue 11's bad-input list: axes, units, NaN rows,
duplicated or backwards stamps, gaps): each refusal is one ``error:`` line naming the file
and the line or key, exit 2, nothing written; a gap bridged under ``on_bad = "bridge"`` is
reported. Set-up: a synthetic static CSV at GEONET 0759 with the station's real RINEX
(the same case as ``test_rel_imu.py``)."""
from __future__ import annotations

import numpy as np
import pytest

from .test_rel_imu import _process_case


def _mutate(cfg, fn=None, toml=None):
    d = cfg.parent
    if fn is not None:
        lines = (d / "imu.csv").read_text().splitlines()
        (d / "imu.csv").write_text("\n".join(fn(lines)) + "\n")
    if toml is not None:
        cfg.write_text(toml(cfg.read_text()))
    return cfg


def _refused(tmp_path, capsys, rel, cfg, *words):
    from deepnav.cli.process import process_command
    code = process_command(cfg, tmp_path / "out")
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    rel.assert_refused(code, err, tmp_path / "out", *words)
    return err[0]


ROW = 100 * 50          # data line index (0-based, after the header) 100 s into the log


def _set(lines, i, col, val):
    f = lines[i].split(",")
    f[col] = val
    lines[i] = ",".join(f)
    return lines


CASES = {
    # name: (csv mutation, toml mutation, words the error line must hold)
    "nan_row": (lambda L: _set(L, ROW + 1, 2, "nan"), None, ["imu.csv", f"line {ROW + 2}"]),
    "nan_time": (lambda L: _set(L, ROW + 1, 0, "nan"), None, ["imu.csv", f"line {ROW + 2}"]),
    "duplicated_stamp": (lambda L: _set(L, ROW + 1, 0, L[ROW].split(",")[0]), None, ["imu.csv", f"line {ROW + 2}"]),
    "backwards_stamp": (lambda L: _set(L, ROW + 1, 0, f"{float(L[ROW].split(',')[0]) - 0.5:.3f}"), None,
                        ["imu.csv", f"line {ROW + 2}"]),
    "gap_5s": (lambda L: L[:ROW + 1] + L[ROW + 1 + 250:], None, ["imu.csv", f"line {ROW + 2}"]),
    "short_row": (lambda L: L[:ROW + 1] + [",".join(L[ROW + 1].split(",")[:4])] + L[ROW + 2:], None,
                  ["imu.csv", f"line {ROW + 2}"]),
    "text_in_number": (lambda L: _set(L, ROW + 1, 3, "0.0.1"), None, ["imu.csv", f"line {ROW + 2}"]),
    "unknown_gyro_unit": (None, lambda t: t.replace('gyro_unit = "rad/s"', 'gyro_unit = "furlong/s"'),
                          ["p.toml", "gyro_unit"]),
    "accel_unit_of_rate": (None, lambda t: t.replace('accel_unit = "m/s^2"', 'accel_unit = "deg/s"'),
                           ["p.toml", "accel_unit"]),
    "left_handed_axes": (None, lambda t: t.replace('rate_hz = "50 Hz"', 'rate_hz = "50 Hz"\naxes = ["x", "y", "-z"]'),
                         ["p.toml", "axes"]),
    "swapped_axes_left_handed": (None, lambda t: t.replace('rate_hz = "50 Hz"',
                                                           'rate_hz = "50 Hz"\naxes = ["y", "x", "z"]'),
                                 ["p.toml", "axes"]),
    "unknown_column": (None, lambda t: t.replace('time = "t"', 'time = "time_s"'), ["imu.csv", "time_s"]),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_process_bad_imu_refused(tmp_path, rel, capsys, name):
    csv_fn, toml_fn, words = CASES[name]
    cfg = _mutate(_process_case(tmp_path, rel, "error", 0), csv_fn, toml_fn)
    # the case builder put a 1e6 spike in row 0: restore it, the case must carry only its own defect
    lines = (tmp_path / "imu.csv").read_text().splitlines()
    f = lines[1].split(",")
    f[4] = "0"
    lines[1] = ",".join(f)
    (tmp_path / "imu.csv").write_text("\n".join(lines) + "\n")
    _refused(tmp_path, capsys, rel, cfg, *words)


def test_process_gap_bridged_and_reported(tmp_path, rel):
    """Under ``on_bad = "bridge"`` a 1-s gap is bridged, reported with its line, and the
    filter (each sample over its own interval) still ends at SPP level at the survey."""
    import warnings

    from deepnav.process import load_process_config, process
    cfg = _process_case(tmp_path, rel, "bridge", 0)
    lines = (tmp_path / "imu.csv").read_text().splitlines()
    f = lines[1].split(",")
    f[4] = "0"
    lines[1] = ",".join(f)
    lines = lines[:ROW + 1] + lines[ROW + 1 + 50:]               # 1 s of samples missing
    (tmp_path / "imu.csv").write_text("\n".join(lines) + "\n")
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        res = process(load_process_config(cfg))
    issues = res.stats["init"]["imu_issues"]
    assert len(issues) == 1 and "1 gap" in issues[0] and f"line {ROW + 2}" in issues[0], issues
    from deepnav.process import summary_text
    assert any("IMU log:" in ln and "gap" in ln for ln in summary_text(res).splitlines())
    R = np.array([-3976219.5082, 3382372.5671, 3652512.9849])
    assert np.linalg.norm(res.forward.ep_r[-1] - R) < 5.0
