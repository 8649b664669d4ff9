"""Noise adaptation (``[filter] adapt_noise``, process.adapt) on the real drive-0708: the
data README's own IMU noise figures (ARW 0.228 deg/sqrt(h), VRW 0.041 m/s/sqrt(h)) are
what a user writes first; with them the loose filter on the 2-cm RTK input is inconsistent
(a fifth of the fixes gated out, repeated divergences: the solution is lost — found by a
new-user trial). The hand-tuned example needs 15x / 30x these figures in the car. The
adaptation is bounded — bias instability x3, white noise x4 at most, measurement sigmas
x5 — so here it must stop at x4, keep the coasts good (the outage result within the
issue's 3 m) and say loudly that consistency would need more (WARNING, exit 3): the old
matching went silently to x16 here and x256 on a walk. (With the consumer grade preset
instead of the README's figures the same drive is consistent at exit 0:
tests/process/test_defaults_real.py.)"""
from __future__ import annotations

from pathlib import Path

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


@pytest.mark.slow
def test_readme_noise_figures_are_matched(tmp_path):
    res = process(_cfg(tmp_path, True))
    na = res.stats["init"]["noise_adaptation"]
    assert na["first_pass"]["norm_robust_std"] > 3 or na["first_pass"]["rejected_frac"] > 0.10   # lost as declared
    assert na["stage"] > 0 and na["white_factor"] == 4.0            # the bound, not x16
    used = na["used"]
    assert used["rejected_frac"] < 0.01 and used["norm_robust_std"] < 1.5   # the rows are consistent now
    assert used["divergences"] > 2 and na["consistent"] is False           # re-starts remain: beyond the bound
    from deepnav.cli.process import process_warnings
    assert any("still inconsistent with the noise at its bounds" in w for w in process_warnings(res))
    assert any(ln.startswith("WARNING: the filter is STILL INCONSISTENT") for ln in summary_text(res).splitlines())
    o = res.stats["outage"]
    assert o["forward_mean_h_m"] < 3.0, o["forward_mean_h_m"]       # the coasts were not degraded


@pytest.mark.slow
def test_without_matching_the_declared_noise_is_kept_and_flagged(tmp_path):
    res = process(_cfg(tmp_path, False))
    assert "noise_adaptation" not in res.stats["init"]
    ig = res.stats["init"]["integrity"]
    assert ig["n_divergence"] >= 1                                    # the monitor sees it
