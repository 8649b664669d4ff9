"""The one loading layer (deepnav.scenarios.loader) under both languages: the same
reading rules (UTF-8, TOML with the line, extends chains with cycle detection, paths
relative to the file that sets them, aliases per file) and messages that name the file
and the key, including the file of the chain that set a bad key."""
from __future__ import annotations

from pathlib import Path

import pytest

from deepnav.io.errors import InputError
from deepnav.process.config import load_process_config
from deepnav.scenarios.config import ScenarioError, load_scenario
from deepnav.scenarios.loader import PROCESS, SCENARIO, convert, load_document

PROC = '[imu]\nformat = "psins_mat"\npath = "data/imu.mat"\n[gnss]\npr_sigma = "4 m"\n'


def _raises(exc, fn, *a):
    with pytest.raises(exc) as e:
        fn(*a)
    return str(e.value)


# ----------------------------------------------------------------------------- scenario values
@pytest.mark.parametrize("table, key, good, choices", [("filter", "frame", "e", "l, e"),
                                                       ("gnss", "orbit_clock", "precise", "none, precise, synthetic"),
                                                       ("gnss", "tropo_mapping", "sine", "niell, sine")])
def test_choice_keys_name_the_file_and_the_toml_key(tmp_path, table, key, good, choices):
    """Used to read 'FilterConfig.frame: expected ...' (the dataclass, not the file key)."""
    p = tmp_path / "c.toml"
    p.write_text(f'extends = "paper"\n[{table}]\n{key} = "x"\n')
    msg = _raises(ScenarioError, load_scenario, p)
    assert msg == f"{p} [{table}]: key '{key}': expected one of {choices}, got 'x'"
    p.write_text(f'extends = "paper"\n[{table}]\n{key} = "{good}"\n')
    sc = load_scenario(p)
    assert getattr(sc.filter if table == "filter" else sc.gnss.errors, key) == good


def test_scenario_toml_error_names_file_and_line(tmp_path):
    p = tmp_path / "t.toml"
    p.write_text('extends = "paper"\n[gnss]\nrate = \n')
    msg = _raises(ScenarioError, load_scenario, p)
    assert msg.startswith(f"{p}: line 3: not valid TOML")


def test_scenario_bad_key_in_an_extended_file_names_that_file(tmp_path):
    (tmp_path / "base.toml").write_text('extends = "paper"\n[imu]\ngyro_drift = "0.1 m"\n[gnss]\nrate = 0\n')
    top = tmp_path / "top.toml"
    top.write_text('extends = "base.toml"\n[scenario]\nname = "top"\n')
    msg = _raises(ScenarioError, load_scenario, top)
    assert msg.startswith(f"{tmp_path / 'base.toml'} [imu]: key 'gyro_drift': unit 'm'"), msg
    (tmp_path / "base.toml").write_text('extends = "paper"\n[gnss]\nrate = 0\n')
    msg = _raises(ScenarioError, load_scenario, top)          # a range error too
    assert msg.startswith(f"{tmp_path / 'base.toml'} [gnss]: key 'rate' must be"), msg
    top.write_text('extends = "base.toml"\n[gnss]\nrate = "1 Hz"\n')     # overridden: fine
    assert load_scenario(top).gnss.rate == 1.0


# ----------------------------------------------------------------------------- processing configs
def test_process_extends_a_user_file_with_its_own_relative_paths(tmp_path):
    (tmp_path / "base").mkdir()
    (tmp_path / "base" / "common.toml").write_text(PROC + 'obs = "rover.obs"\n[filter]\ngate = 16\n')
    top = tmp_path / "run.toml"
    top.write_text('extends = "base/common.toml"\n[gnss]\npr_sigma_m = "2 m"\n[run]\nname = "r"\n')
    cfg = load_process_config(top)
    assert Path(cfg.imu.path) == (tmp_path / "base" / "data" / "imu.mat").resolve()   # relative to base/
    assert Path(cfg.gnss.obs) == (tmp_path / "base" / "rover.obs").resolve()
    assert cfg.gnss.pr_sigma == 2.0             # the top file wins (its alias, per file: no conflict)
    assert cfg.filter.gate == 16.0 and cfg.name == "r"


def test_process_extends_chain_cycle_missing_and_type(tmp_path):
    (tmp_path / "a.toml").write_text('extends = "b.toml"\n' + PROC)
    (tmp_path / "b.toml").write_text('extends = "a.toml"\n')
    e = _raises(InputError, load_process_config, tmp_path / "a.toml")
    assert "'extends'" in e and "cycle" in e and "b.toml" in e
    (tmp_path / "m.toml").write_text('extends = "gone.toml"\n' + PROC)
    e = _raises(InputError, load_process_config, tmp_path / "m.toml")
    assert e.startswith("m.toml, column 'extends': ") and "gone.toml: file not found" in e
    (tmp_path / "n.toml").write_text('extends = 3\n' + PROC)
    assert "expected a file path, got an integer" in _raises(InputError, load_process_config, tmp_path / "n.toml")
    (tmp_path / "p.toml").write_text('extends = "paper"\n' + PROC)          # no presets in this language
    assert "paper: file not found" in _raises(InputError, load_process_config, tmp_path / "p.toml")


def test_process_errors_name_the_file_of_the_chain_that_set_the_key(tmp_path):
    (tmp_path / "base.toml").write_text(PROC + 'zz = 1\n')
    (tmp_path / "top.toml").write_text('extends = "base.toml"\n')
    with pytest.raises(InputError) as ei:
        load_process_config(tmp_path / "top.toml")
    assert ei.value.file == "base.toml" and ei.value.field == "gnss.zz" and "unknown key" in str(ei.value)
    (tmp_path / "base.toml").write_text(PROC + 'prr_sigma = "-1 m/s"\n')              # a range error
    with pytest.raises(InputError) as ei:
        load_process_config(tmp_path / "top.toml")
    assert ei.value.file == "base.toml" and ei.value.field == "gnss.prr_sigma" and "must be" in str(ei.value)
    (tmp_path / "base.toml").write_text(PROC + "[filter\n")                            # syntax, with its line
    with pytest.raises(InputError) as ei:
        load_process_config(tmp_path / "top.toml")
    assert ei.value.file == "base.toml" and ei.value.line == 6 and "not valid TOML" in str(ei.value)


def test_process_undecodable_and_missing_files(tmp_path):
    p = tmp_path / "latin.toml"
    p.write_bytes(b'[run]\nname = "caf\xe9"\n')
    e = _raises(InputError, load_process_config, p)
    assert e.startswith("latin.toml: not a UTF-8 text file (byte 17")
    assert _raises(InputError, load_process_config, tmp_path / "nope.toml") == "nope.toml: file not found"


# ----------------------------------------------------------------------------- the layer itself
def test_one_converter_for_both_languages():
    def fail(reason, sub=""):
        return ValueError(sub + ": " + reason)
    assert convert("40 arcmin", "angle", "deg", fail=fail) == pytest.approx(40 / 60 * 3.141592653589793 / 180)
    assert convert(2, "angle", "deg", fail=fail) == pytest.approx(2 * 3.141592653589793 / 180)
    assert convert([1, "2 km"], "length", "m", shape="either", fail=fail) == (1.0, 2000.0)
    assert convert(1, "length", "m", shape="either", fail=fail) == 1.0
    with pytest.raises(ValueError, match=r"^\[1\]: unit 's' is not a unit of length"):
        convert([1, "2 s"], "length", "m", shape=2, fail=fail)
    with pytest.raises(ValueError, match="expected a list of 3 values, got a list of length 2"):
        convert([1, 2], "length", "m", shape=3, fail=fail)
    with pytest.raises(ValueError, match=r"expected a boolean \(true or false\), got an integer"):
        convert(1, "bool", fail=fail)
    with pytest.raises(ValueError, match="expected one of a, b, got 'c'"):
        convert("c", "str", choices=("a", "b"), fail=fail)
    with pytest.raises(ValueError, match="value is not finite"):
        convert("1e400 m", "length", "m", fail=fail)


def test_same_document_rules_in_both_dialects(tmp_path):
    """One merge rule: tables merged key by key, the later file wins, arrays replaced."""
    (tmp_path / "b.toml").write_text('[gnss]\npr_sigma = 1\nel_mask = 5\n[[events.outage]]\nstart = 1\n')
    (tmp_path / "t.toml").write_text('extends = "b.toml"\n[gnss]\nel_mask = 7\n[[events.outage]]\nstart = 2\n')
    for d in (SCENARIO, PROCESS):
        origins = {}
        doc, where, path = load_document(tmp_path / "t.toml", d, None, origins)
        assert doc["gnss"] == {"pr_sigma": 1, "el_mask": 7}
        assert doc["events"]["outage"] == [{"start": 2}]
        assert set(origins.values()) == {str(tmp_path / "b.toml") if d is SCENARIO else "b.toml"}
        assert ("gnss", "el_mask") not in origins and ("events", "outage") not in origins


def test_preset_name_beside_a_directory_of_that_name(tmp_path, monkeypatch):
    """``extends = "paper"`` (and ``deepnav run paper``) in a working directory that holds
    a directory called ``paper`` (e.g. the output of ``deepnav paper -o paper``) names the
    preset, not the directory (was: "paper: cannot read the file (Is a directory)")."""
    from deepnav.scenarios.config import load_scenario
    (tmp_path / "paper").mkdir()
    f = tmp_path / "s.toml"
    f.write_text('extends = "paper"\n[scenario]\nname = "beside"\n')
    monkeypatch.chdir(tmp_path)
    sc = load_scenario("s.toml")
    assert sc.name == "beside" and sc.trajectory_kind == "ballistic"
    assert load_scenario("paper").name == load_scenario(None).name
