"""Bad TDCP settings are one ``error:`` naming the key, exit 2, nothing written (issue 20):
``[gnss] use_tdcp`` with a GNSS input that has no carrier phase (an RTKLIB .pos) or with
loose coupling, an unknown ``tdcp_pairs``, a negative ``phase_sigma``; in a scenario,
``[filter] use_tdcp`` without the simulated carrier phase."""
from __future__ import annotations

import pytest

from deepnav.io.errors import InputError
from deepnav.process.config import load_process_config
from deepnav.scenarios.config import load_scenario
from deepnav.scenarios.loader import ScenarioError

BASE = """[imu]
format = "csv"
path = "imu.csv"
[imu.layout]
kind = "rate"
gyro_unit = "rad/s"
accel_unit = "g"
time = "t"
"""


@pytest.mark.parametrize("gnss, filt, field", [
    ('format = "pos"\npath = "x.pos"\nuse_tdcp = true', 'coupling = "loose"', "gnss.use_tdcp"),
    ('format = "rinex"\nobs = "x.obs"\nnav = "x.nav"\nuse_tdcp = true', 'coupling = "loose"', "gnss.use_tdcp"),
    ('format = "rinex"\nobs = "x.obs"\nnav = "x.nav"\nuse_tdcp = true\ntdcp_pairs = "every"', "", "gnss.tdcp_pairs"),
    ('format = "rinex"\nobs = "x.obs"\nnav = "x.nav"\nuse_tdcp = true\nphase_sigma = -0.01', "", "gnss.phase_sigma"),
])
def test_process_tdcp_config_errors(tmp_path, gnss, filt, field):
    p = tmp_path / "c.toml"
    p.write_text(BASE + "[gnss]\n" + gnss + "\n" + ("[filter]\n" + filt + "\n" if filt else ""))
    with pytest.raises(InputError) as e:
        load_process_config(p)
    assert e.value.field == field, str(e.value)
    assert "c.toml" in str(e.value)


def test_scenario_use_tdcp_needs_the_simulated_phase(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('extends = "walk-consumer"\n[filter]\nuse_tdcp = true\n')
    with pytest.raises(ScenarioError, match=r"s\.toml \[filter\].*carrier_phase = true"):
        load_scenario(str(p))
    p.write_text('extends = "walk-consumer"\n[gnss]\ncarrier_phase = true\n[filter]\nuse_tdcp = true\n')
    assert "clone" in load_scenario(str(p)).filter.layout
