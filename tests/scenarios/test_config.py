
import pytest

from deepnav.constants import ARCMIN, ARCSEC, DEG, DEG_PER_H, G0
from deepnav.scenarios.config import ScenarioError, load_scenario, preset_names
from deepnav.scenarios.units import parse_quantity


def test_quantities():
    assert parse_quantity("40 arcmin", "angle", "deg", "k") == pytest.approx(40 * ARCMIN)
    assert parse_quantity(2.0, "angle", "deg", "k") == pytest.approx(2 * DEG)
    assert parse_quantity("2e-4 g0", "acceleration", "m/s^2", "k") == pytest.approx(2e-4 * G0)
    assert parse_quantity("0.1 deg/h", "angular_rate", "deg/h", "k") == pytest.approx(0.1 * DEG_PER_H)
    assert parse_quantity("2e-5 1/g0", "inverse_acceleration", "1/(m/s^2)", "k") == pytest.approx(2e-5 / G0)
    with pytest.raises(ValueError, match="'m' is not a unit of angle"):
        parse_quantity("3 m", "angle", "deg", "[imu] key 'x'")
    with pytest.raises(ValueError, match="cannot read"):
        parse_quantity("fast", "speed", "m/s", "k")


def test_presets_load():
    names = preset_names()
    assert {"paper", "paper-few-sats", "paper-outage", "aircraft"} <= set(names)
    for n in names:
        sc = load_scenario(n)
        assert sc.name == n


def test_paper_preset_is_table_1():
    sc = load_scenario("paper")
    assert sc.imu.accel_bias == pytest.approx(2e-4 * G0)
    assert sc.imu.accel_misalign == pytest.approx(20 * ARCSEC)
    assert sc.gnss.rate == 100.0
    assert sc.gnss.errors.pr_sigma_m * 3 == pytest.approx(10.0, rel=1e-6)
    assert sc.gnss.errors.prr_sigma_m_s * 3 == pytest.approx(0.3)
    assert [3 * a / ARCMIN for a in sc.filter.att_sigma] == pytest.approx([4.5, 40.0, 4.5], rel=1e-6)
    assert sc.filter.layout.n == 38


def _write(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def test_extends_and_override(tmp_path):
    p = _write(tmp_path, 'extends = "paper"\n[imu]\ngrade = "tactical"\ngyro_drift = "3 deg/h"\n'
                         '[filter]\nblocks = ["pos", "vel", "att", "accel_bias", "gyro_drift", "clock"]\n'
                         '[[events.outage]]\nstart = "5 min"\nduration = "60 s"\n')
    sc = load_scenario(p)
    assert sc.imu.gyro_drift == pytest.approx(3 * DEG_PER_H)
    assert sc.filter.layout.n == 17
    assert sc.outages[0].start == 300.0
    assert sc.gnss.rate == 100.0            # from the preset


@pytest.mark.parametrize("text, msg", [
    ("[imu]\ngyro_drfit = 0.1\n", "unknown key 'gyro_drfit'"),
    ("[imu]\ngyro_drift = true\n", "key 'gyro_drift'"),
    ("[imu]\ngyro_drift = '0.1 m'\n", "not a unit of angular rate"),
    ("[filter]\ncoupling = 'deep-ish'\n", "key 'coupling'"),
    ("[filter]\nclosed_loop = 1\n", "expected a boolean"),
    ("[trajectory]\nkind = 'segments'\n", "needs a [trajectory.segments] table"),
    ("[[events.outage]]\nstart = '1 s'\n", "missing key 'duration'"),
    ("[gnss]\nrate = '400 Hz'\n", "key 'rate' must be in"),
    ("[imu\n", "not valid TOML"),
    ("[bogus]\n", "unknown key 'bogus'"),
])
def test_bad_scenarios_name_file_and_key(tmp_path, text, msg):
    p = _write(tmp_path, 'extends = "paper"\n' + text if not text.startswith("[imu\n") else text)
    with pytest.raises(ScenarioError) as e:
        load_scenario(p)
    assert msg in str(e.value)
    assert str(p) in str(e.value)


def test_unknown_preset():
    with pytest.raises(ScenarioError, match="unknown preset"):
        load_scenario("no-such-preset")
