"""Scenario keys of the whole-receiver design (issue 24): a stage's ``throttle_next`` and
the embedded constellations' ``systems``, refused at load with the file, table and key."""
from __future__ import annotations

import pytest

from deepnav.scenarios.config import load_scenario
from deepnav.scenarios.loader import ScenarioError

_STAGES = '''extends = "paper"
[[trajectory.ballistic.stages]]
burn_time = "30 s"
accel0 = "40 m/s^2"
mass_ratio = 0.9
ramp_up = "0 s"
ramp_down = "1 s"
throttle_next = true
coast_after = "{coast}"
[[trajectory.ballistic.stages]]
burn_time = "20 s"
accel0 = "80 m/s^2"
mass_ratio = 0.95
ramp_up = "{ramp}"
'''


def test_throttle_next_loads_into_the_stage(tmp_path):
    f = tmp_path / "t.toml"
    f.write_text(_STAGES.format(coast="0 s", ramp="1 s"))
    st = load_scenario(f).ballistic.stages
    assert st[0].throttle_next and not st[1].throttle_next and st[1].ramp_up == 1.0


@pytest.mark.parametrize("coast, ramp, why", [("0 s", "0.5 s", "ramp_up equal"), ("2 s", "1 s", "coast_after = 0")])
def test_inconsistent_throttle_refused_naming_the_key(tmp_path, coast, ramp, why):
    f = tmp_path / "t.toml"
    f.write_text(_STAGES.format(coast=coast, ramp=ramp))
    with pytest.raises(ScenarioError) as e:
        load_scenario(f)
    msg = str(e.value)
    assert msg.startswith(str(f)) and "[trajectory.ballistic.stages][0]" in msg
    assert "key 'throttle_next'" in msg and why in msg


def test_embedded_systems_letters(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('extends = "paper"\n[gnss]\nsystems = "GR"\n')
    with pytest.raises(ScenarioError, match=r"\[gnss\]: key 'systems' must be distinct letters of GEC"):
        load_scenario(f)
    f.write_text('extends = "paper"\n[gnss]\nsystems = "GEC"\n')
    assert load_scenario(f).gnss.systems == "GEC"
