"""Processing config: TOML with human units; every error names the file and the key."""
from __future__ import annotations

import numpy as np
import pytest

from deepnav.constants import DEG, DEG_PER_H, MG
from deepnav.io.errors import InputError
from deepnav.process import align_epochs, load_process_config

BASE = """
[imu]
format = "psins_mat"
path = "imu.mat"
gyro_bias = "6e-4 rad/s"
accel_bias = "30 mg"
gyro_bi = "5 deg/h"
[gnss]
pr_sigma = "40 cm"
el_mask = 15
[init]
att_sigma = ["1 deg", "1 deg", "3 deg"]
[filter]
lever_arm = ["1 m", "-20 cm", 0.5]
cov_rate = "25 Hz"
"""


def _write(tmp_path, text, name="p.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_units_converted_once_and_paths_relative(tmp_path):
    cfg = load_process_config(_write(tmp_path, BASE))
    assert cfg.imu.gyro_bias == pytest.approx(6e-4)
    assert cfg.imu.accel_bias == pytest.approx(30 * MG)
    assert cfg.imu.gyro_bi == pytest.approx(5 * DEG_PER_H)
    assert cfg.gnss.pr_sigma == pytest.approx(0.4)
    assert cfg.gnss.el_mask == pytest.approx(15 * DEG)          # default unit deg
    assert cfg.init.att_sigma == pytest.approx((DEG, DEG, 3 * DEG))
    assert cfg.filter.lever_arm == pytest.approx((1.0, -0.2, 0.5))
    assert cfg.filter.cov_rate == 25.0
    assert cfg.imu.path == str(tmp_path / "imu.mat")
    assert cfg.gnss.path == cfg.imu.path                        # PSINS GNSS from the same file
    spec = cfg.imu.spec(200.0)
    assert spec.sigma_vector()[15] == pytest.approx(6e-4)       # 1-sigma back from the 3-sigma spec


@pytest.mark.parametrize("edit, field, words", [
    (("[gnss]", "[gnss]\nprsigma = 3"), "gnss.prsigma", "unknown key"),
    (("pr_sigma = \"40 cm\"", "pr_sigma = \"40 s\""), "gnss.pr_sigma", "not a unit of length"),
    (("pr_sigma = \"40 cm\"", "pr_sigma = true"), "gnss.pr_sigma", "boolean"),
    (("el_mask = 15", "el_mask = \"fifteen\""), "gnss.el_mask", "cannot read"),
    (("cov_rate = \"25 Hz\"", "cov_rate = \"-5 Hz\""), "filter.cov_rate", "positive"),
    (("lever_arm = [\"1 m\", \"-20 cm\", 0.5]", "lever_arm = [1, 2]"), "filter.lever_arm", "list of 3"),
    (("[filter]", "[filter]\nlayout = \"big\""), "filter.layout", "bias17"),
    (("[filter]", "[filter]\nsmoother = \"yes\""), "filter.smoother", "true or false"),
    (("[init]", "[inti]"), "inti", "unknown section"),
])
def test_errors_name_file_and_key(tmp_path, edit, field, words):
    p = _write(tmp_path, BASE.replace(*edit, 1))
    with pytest.raises(InputError) as ei:
        load_process_config(p)
    e = ei.value
    assert e.file == "p.toml"
    assert e.field == field
    assert words in str(e)
    assert "\n" not in str(e)


def test_toml_syntax_error_has_line(tmp_path):
    p = _write(tmp_path, BASE + "\n[gnss\n")
    with pytest.raises(InputError) as ei:
        load_process_config(p)
    assert ei.value.line is not None and ei.value.line >= 15


def test_missing_config(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_process_config(tmp_path / "nope.toml")


def test_align_epochs_nearest_sample_and_span():
    T = 0.005
    t = 100.0 + T * np.arange(1, 1001)        # sample ends; one late sample
    t[500] += 0.003
    sow = np.array([99.0, 100.5, 101.0025, 102.5, 106.0])
    i, dt, ok = align_epochs(t, sow, T)
    assert i[1] == 99 and dt[1] == pytest.approx(0.0, abs=1e-12)
    assert abs(dt[2]) <= T / 2 + 1e-12 and ok[2]
    assert not ok[0] and not ok[4]            # outside the IMU span
    assert ok[3] and i[3] == 499


def test_negative_outage_count_names_its_own_key(tmp_path):
    """``[outage] count = -1`` is refused naming ``outage.count`` (the pattern check used
    to run first and name ``outage.length``)."""
    import pytest as _pt

    from deepnav.io.errors import InputError
    from deepnav.process import load_process_config
    p = tmp_path / "p.toml"
    p.write_text('[imu]\nformat = "psins_imu"\npath = "x.imu"\n[gnss]\nformat = "rinex"\nobs = "a.o"\nnav = "a.n"\n'
                 '[outage]\ncount = -1\n')
    with _pt.raises(InputError, match="outage.count"):
        load_process_config(p)
