"""Noise adaptation (``[filter] adapt_noise``, process.adapt) on the real drive-0708: the
data README's own IMU noise figures (ARW 0.228 deg/sqrt(h), VRW 0.041 m/s/sqrt(h)) are
what a user writes first; with them the loose filter on the 2-cm RTK input is inconsistent
(a fifth of the fixes gated out, repeated divergences: the solution is lost — found by a
new-user trial). The hand-tuned example needs 15x / 30x these figures in the car. A
datasheet figure describes the sensor on a bench; the adaptation adds an installation
term (the car's vibration) on top of it, bounded by 4 x the larger of the declared and
the grade's density (white), 3 x for the bias instability, x5 for the measurement sigmas:
here the rows become consistent (ARW up to 2 deg/sqrt(h), VRW 0.8 m/s/sqrt(h)), the
declared figures are kept and the added term reported, and the coasts stay within the
issue's 3 m; the data-only newcomer config ends at exit 0, while the hand-tuned example's
gate with these figures keeps three monitor re-starts and says so loudly. The old matching went silently to x16 here and
x256 on a walk; a pass the bounds cannot fix is a WARNING (test_trials_regressions)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deepnav.process import load_process_config, process, summary_text

from .conftest import DATA

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "process_drive_0708.toml"
DRIVE = (DATA / "drive-0708").resolve()


def _cfg(tmp_path, adapt: bool):
    if not (DRIVE / "imu_1934.csv").is_file():
        pytest.skip(f"real data not found: {DRIVE}")
    txt = EXAMPLE.read_text().replace("plots = true", "plots = false")
    txt = txt.replace('"../../shared/data/drive-0708', f'"{DRIVE}').replace('"../shared/data/drive-0708', f'"{DRIVE}')
    lines = []
    for ln in txt.splitlines():
        if ln.startswith("arw ="):
            ln = 'arw = "0.228 deg/sqrt(h)"'
        elif ln.startswith("vrw ="):
            ln = 'vrw = "0.041 m/s/sqrt(h)"'
        lines.append(ln)
        if ln.strip() == "[filter]":
            lines.append(f"adapt_noise = {str(adapt).lower()}")
    p = tmp_path / f"drive_{adapt}.toml"
    p.write_text("\n".join(lines) + "\n")
    return load_process_config(p)


def _assert_adapted_within_bounds(res):
    from deepnav.cli.process import process_warnings
    na = res.stats["init"]["noise_adaptation"]
    assert na["first_pass"]["norm_robust_std"] > 3 or na["first_pass"]["rejected_frac"] > 0.10 \
        or na["first_pass"]["divergences"] > 2                                  # lost as declared
    assert na["stage"] > 0 and na["white_factor"] <= 4.0 and na["bi_factor"] <= 3.0   # the bounds, not x16
    used = na["used"]
    assert used["rejected_frac"] < 0.01 and used["norm_robust_std"] < 1.5      # the rows are consistent now
    # more than two re-starts left is a broad problem: then loud (exit 3), else exit 0
    loud = any("still inconsistent with the noise at its bounds" in w for w in process_warnings(res))
    assert na["consistent"] == (used["divergences"] <= 2) and loud == (not na["consistent"])
    assert res.stats["init"]["integrity"]["n_reinit"] <= used["divergences"]
    # the declared datasheet figures are kept; the installation term is reported beside them
    assert abs(res.config.imu.arw - 0.228 * np.pi / 180 / 60) < 1e-12 and na["arw_added"] > 0 and na["vrw_added"] > 0
    head = "warning: noise adapted" if na["consistent"] else "WARNING: the filter is STILL INCONSISTENT"
    assert any(ln.startswith(head) and "installation noise added to the declared" in ln
               for ln in summary_text(res).splitlines())
    o = res.stats["outage"]
    assert o["forward_mean_h_m"] < 3.0, o["forward_mean_h_m"]       # the bound, as the tuned example
    assert res.stats["spp_invariant"]["ok"], res.stats["spp_invariant"]
    return na


@pytest.mark.slow
def test_readme_noise_figures_are_matched(tmp_path):
    _assert_adapted_within_bounds(process(_cfg(tmp_path, True)))


NEWCOMER = """
[run]
reference = "{d}/gnss_1934_sf.pos"
plots = false
[imu]
format = "csv"
path = "{d}/imu_1934.csv"
on_bad = "bridge"
time_offset = "auto"
mount_rpy = ["180 deg", "-6.79 deg", "185.35 deg"]
mount_inverse = true
arw = "0.228 deg/sqrt(h)"
vrw = "70 ug/sqrt(Hz)"
[imu.layout]
kind = "rate"
gyro_unit = "deg/s"
accel_unit = "g"
header_rows = 0
ax = 0
ay = 1
az = 2
gx = 3
gy = 4
gz = 5
time = 6
time_unit = "ms"
time_scale = "tag"
[gnss]
format = "pos"
path = "{d}/gnss_1934_sf.pos"
[filter]
coupling = "loose"
lever_arm = ["0 m", "-0.05 m", "0 m"]
nhc = true
[outage]
start = "243298.499 s"
length = "14.75 s"
period = "45 s"
count = 11
"""


@pytest.mark.slow
def test_newcomer_config_with_the_readme_noise(tmp_path):
    from deepnav.cli.process import process_warnings
    """A config that only describes the data as its README does — columns, units, tag,
    mounting, lever arm, the author's noise figures — with time_offset "auto" and NHC for
    a car, no grade, nothing tuned (it used to end at exit 3: never worse than SPP
    violated, 0.59 m from the RTK fixes outside the outages)."""
    if not (DRIVE / "imu_1934.csv").is_file():
        pytest.skip(f"real data not found: {DRIVE}")
    p = tmp_path / "newcomer.toml"
    p.write_text(NEWCOMER.format(d=DRIVE))
    res = process(load_process_config(p))
    na = _assert_adapted_within_bounds(res)
    assert na["consistent"] and process_warnings(res) == []                     # exit 0
    assert res.stats["outage"]["outside"]["rms_h_m"] < 0.05


@pytest.mark.slow
def test_without_matching_the_declared_noise_is_kept_and_flagged(tmp_path):
    res = process(_cfg(tmp_path, False))
    assert "noise_adaptation" not in res.stats["init"]
    ig = res.stats["init"]["integrity"]
    assert ig["n_divergence"] >= 1                                    # the monitor sees it
