"""The key table of both configuration languages against the loaders themselves.

The loaders are probed as black boxes: (1) every key of the table is accepted (a file
setting it is never refused as an *unknown key*); (2) every key a loader lists as allowed
in its own unknown-key error is in the table (so a key added to a loader or to one of its
dataclasses without a row fails here); (3) every range is enforced (a value just outside
it is refused naming the key); (4) every key has a meaning, every numeric key a unit and
a range, every choice key its choices; (5) the defaults of the table are the models';
(6) docs/config.md is what the generator writes; (7) the scenario layer does not import
the processing layer above it.
"""
from __future__ import annotations

import ast
import math
import re
from pathlib import Path

import pytest

from deepnav.io.errors import InputError
from deepnav.process import ranges as PR
from deepnav.process.config import load_process_config
from deepnav.scenarios import ranges as SR
from deepnav.scenarios.config import ScenarioError, load_scenario
from deepnav.scenarios.schema import markdown, process_keys, scenario_keys
from deepnav.scenarios.units import UNITS

ROOT = Path(__file__).resolve().parents[2]
SK, PK = scenario_keys(), process_keys()
P_SECTIONS = sorted({r.section for r in PK if r.section})
# keys the scenario loader pops before its generic unknown-key check (not in its 'allowed' list)
POPPED = {"imu": {"grade"}, "filter": {"coupling", "layout", "blocks", "tuning", "initial_errors", "use_tdcp"},
          "": {"extends"}}


def _required(rows, sec, skip):
    return "".join(f"{r.name} = 1\n" for r in rows if r.section == sec and r.default == "required"
                   and r.name != skip and r.type.startswith(("quantity", "integer", "number")))


def _scenario_text(sec: str, key: str, value: str) -> str:
    line = f"{key} = {value}\n"
    if sec == "":
        return line
    if sec.startswith("trajectory.segments.legs[type="):
        typ = sec.split("=")[1].rstrip("]")
        return ("[trajectory.segments]\nlat0 = 1\nlon0 = 1\n[[trajectory.segments.legs]]\n"
                f"type = '{typ}'\n" + _required(SK, sec, key) + line)
    if sec == "trajectory.segments.legs[]":
        return "[trajectory.segments]\nlat0 = 1\nlon0 = 1\n[[trajectory.segments.legs]]\n" + line
    if sec == "trajectory.segments":
        return ("[trajectory.segments]\n" + _required(SK, sec, key) + line
                + ("" if key == "legs" else "[[trajectory.segments.legs]]\ntype = 'straight'\nduration = 1\n"))
    if sec.endswith("[]"):
        return f"[[{sec[:-2]}]]\n" + _required(SK, sec, key) + line
    return f"[{sec}]\n" + line


def _scenario_error(tmp_path, text: str) -> str:
    p = tmp_path / "probe.toml"
    p.write_text(text)
    try:
        load_scenario(p)
    except Exception as e:          # noqa: BLE001  (any refusal; we only look for 'unknown key')
        assert "not valid TOML" not in str(e), (text, str(e))
        return str(e)
    return ""


def _allowed(msg: str) -> set[str]:
    m = re.search(r"\(allowed: ([^)]*)\)", msg)
    assert m, msg
    return {s.strip() for s in m.group(1).split(",") if s.strip()}


def test_every_scenario_schema_key_is_accepted(tmp_path):
    for r in SK:
        msg = _scenario_error(tmp_path, _scenario_text(r.section, r.name, "'zz?'"))
        assert f"unknown key '{r.name}'" not in msg, (r.path, msg)


def test_every_key_the_scenario_loader_accepts_is_in_the_schema(tmp_path):
    sections = {r.section for r in SK}
    for sec in sorted(sections - {"trajectory.segments.legs[]"}):
        msg = _scenario_error(tmp_path, _scenario_text(sec, "zz_probe", "1"))
        assert "unknown key 'zz_probe'" in msg, (sec, msg)
        allowed = _allowed(msg)
        schema = {r.name for r in SK if r.section == sec}
        if sec == "":               # the top level lists its tables
            schema = {s.split(".")[0].rstrip("[]") for s in sections if s}
        assert allowed <= schema, (sec, allowed - schema)
        assert schema - allowed <= POPPED.get(sec, set()), (sec, schema - allowed)
    msg = _scenario_error(tmp_path, "[events]\nzz_probe = 1\n")
    assert _allowed(msg) == {s.split(".")[1].rstrip("[]") for s in sections if s.startswith("events.")}


def _process_text(sec: str, key: str, value: str) -> str:
    base = {"format": "'csv'" if sec == "imu.layout" else "'psins_mat'", "path": "'x.csv'"}
    imu = "[imu]\n" + "".join(f"{k} = {v}\n" for k, v in base.items() if not (sec == "imu" and k == key))
    line = f"{key} = {value}\n"
    if sec == "":                       # top level (extends): before any table
        return line + imu
    if (sec, key) == ("outage", "count"):     # a pattern is checked (length, period) before the ranges
        line += "length = 1\nperiod = 2\n"
    if sec == "imu":
        return imu + line
    return imu + f"[{sec}]\n" + line


def _process_error(tmp_path, text: str) -> str:
    p = tmp_path / "probe.toml"
    p.write_text(text)
    try:
        load_process_config(p)
    except Exception as e:          # noqa: BLE001
        assert "not valid TOML" not in str(e), (text, str(e))
        return str(e)
    return ""


def test_every_process_schema_key_is_accepted(tmp_path):
    for r in PK:
        msg = _process_error(tmp_path, _process_text(r.section, r.name, "'zz?'"))
        assert not (f"'{r.section}.{r.name}'" in msg and "unknown key" in msg), (r.path, msg)
        assert "unknown key" not in msg, (r.path, msg)


def test_every_key_the_process_loader_accepts_is_in_the_schema(tmp_path):
    for sec in P_SECTIONS:
        msg = _process_error(tmp_path, _process_text(sec, "zz_probe", "1"))
        assert "unknown key" in msg, (sec, msg)
        assert _allowed(msg) == {r.name for r in PK if r.section == sec}, sec
    msg = _process_error(tmp_path, "[zz_probe]\n")
    assert "unknown section" in msg
    assert _allowed(msg) == {s.split(".")[0] for s in P_SECTIONS}


def _outside(lo, hi, lo_open, integer):
    """A value just outside the range (below lo; above hi when lo is -inf); None: none."""
    if lo == -math.inf:
        if hi == math.inf:
            return None
        return int(hi) + 1 if integer else hi + max(1.0, abs(hi))
    if integer:
        return int(lo) if lo_open else int(lo) - 1
    return lo if lo_open else lo - max(1.0, abs(lo))


def _si_unit(r):
    return next(iter(UNITS[r.dimension])) if r.dimension in UNITS else ""


def _probe_value(r, x) -> str:
    """TOML text of the SI value ``x`` for key ``r`` (``x`` None: nan, read in the key's unit)."""
    integer = r.type.startswith("integer")
    if x is None:
        v = "nan"
    elif integer or "," in r.dimension:
        v = str(x) if integer else repr(x)
    else:
        v = f"'{f'{x!r} {_si_unit(r)}'.strip()}'" if r.dimension else repr(x)
    if r.shape == "3x3":
        return "[" + ", ".join(["[" + ", ".join([v] * 3) + "]"] * 3) + "]"
    n = re.match(r"list of (\d+)", r.type)
    if n:
        return "[" + ", ".join([v] * int(n.group(1))) + "]"
    return v


@pytest.mark.parametrize("lang", ["scenario", "process"])
def test_every_range_is_in_the_schema_and_enforced(tmp_path, lang):
    rows, table = (SK, SR.RANGES) if lang == "scenario" else (PK, PR.RANGES)
    by = {(r.section, r.name): r for r in rows}
    assert set(table) <= set(by), set(table) - set(by)         # no range of an undocumented key
    assert set(table) == {p for p, r in by.items() if r.range is not None}
    for (sec, key), (lo, hi, lo_open, _u) in table.items():
        r = by[(sec, key)]
        assert r.range_text(), r.path
        x = _outside(lo, hi, lo_open, r.type.startswith("integer"))
        v = _probe_value(r, x)
        if lang == "scenario":
            msg = _scenario_error(tmp_path, _scenario_text(sec, key, v))
            assert re.search(rf"key '([a-z_]+\[\d+\]\.)?{key}'", msg) and ("must be" in msg or "not finite" in msg), \
                (r.path, v, msg)
        else:
            msg = _process_error(tmp_path, _process_text(sec, key, v))
            assert f"{sec}.{key}" in msg and ("must be" in msg or "not finite" in msg), (r.path, v, msg)


def test_every_key_has_a_meaning_and_a_type():
    for r in SK + PK:
        assert r.meaning and r.type, r.path
    paths = [(r.language, r.path) for r in SK + PK]
    assert len(paths) == len(set(paths))


def test_docs_config_md_is_generated():
    p = ROOT / "docs" / "config.md"
    assert p.read_text(encoding="utf-8") == markdown(), \
        "docs/config.md differs: python -m deepnav.scenarios.schema --write docs/config.md"


def test_cli_keys_lists_every_key_including_those_without_unit():
    from typer.testing import CliRunner

    from deepnav.cli.main import app
    r = CliRunner().invoke(app, ["scenarios", "--keys"])
    assert r.exit_code == 0, r.stdout
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith(("scenario  ", "process  "))]
    assert len(lines) == len(SK) + len(PK)
    for want in ("scenario  [trajectory] file  ", "scenario  [imu] grade  ", "scenario  [gnss] source  ",
                 "scenario  [gnss] clock  ", "scenario  [filter] layout  ", "scenario  [filter] frame  ",
                 "scenario  [filter] gate  ", "scenario  [filter] instrument_rw  ", "process  [gnss] iono  "):
        assert any(ln.startswith(want) for ln in lines), want


def _filter_clk(tmp_path, text):
    p = tmp_path / "a.toml"
    p.write_text('extends = "paper"\n' + text)
    return load_scenario(p)


def test_aliases_give_the_same_value_and_refuse_both(tmp_path):
    sc = _filter_clk(tmp_path, "[gnss]\npr_sigma_m = '2 m'\nprr_sigma_m_s = 0.05\n[filter]\nmode = 'loose'\n"
                               "cov_rate_hz = '20 Hz'\n")
    assert sc.gnss.errors.pr_sigma_m == 2.0 and sc.gnss.errors.prr_sigma_m_s == 0.05
    assert sc.filter_mode == "loose" and sc.filter.cov_rate_hz == 20.0
    with pytest.raises(ScenarioError, match=r"\[gnss\]: key 'pr_sigma_m': alias of 'pr_sigma'"):
        _filter_clk(tmp_path, "[gnss]\npr_sigma = 2\npr_sigma_m = 3\n")
    p = tmp_path / "p.toml"
    p.write_text("[imu]\nformat = 'psins_mat'\npath = 'x.mat'\n[gnss]\npr_sigma_m = '40 cm'\n"
                 "prr_sigma_m_s = 0.2\n[filter]\nmode = 'loose'\ncov_rate_hz = 10\n[init]\n"
                 "clk_sigma = ['3 km', '20 cm/s']\n".replace("20 cm/s", "0.2 m/s"))
    cfg = load_process_config(p)
    assert cfg.gnss.pr_sigma == pytest.approx(0.4) and cfg.gnss.prr_sigma == 0.2
    assert cfg.filter.coupling == "loose" and cfg.filter.cov_rate == 10.0
    assert cfg.init.clk_sigma == (3000.0, 0.2)
    p.write_text("[imu]\nformat = 'psins_mat'\npath = 'x.mat'\n[filter]\nmode = 'loose'\ncoupling = 'tight'\n")
    with pytest.raises(InputError, match="filter.mode.*alias of 'coupling'"):
        load_process_config(p)


# one concept, one name: (section, key in both languages, its old names)
ONE_NAME = [("gnss", "pr_sigma", ("pr_sigma_m",)), ("gnss", "prr_sigma", ("prr_sigma_m_s",)),
            ("filter", "coupling", ("mode",)), ("filter", "cov_rate", ("cov_rate_hz",))]
_NEW = "[gnss]\npr_sigma = '0.4 m'\nprr_sigma = '0.05 m/s'\n[filter]\ncoupling = 'loose'\ncov_rate = '20 Hz'\n"
_OLD = ("[gnss]\npr_sigma_m = '0.4 m'\nprr_sigma_m_s = '0.05 m/s'\n[filter]\nmode = 'loose'\n"
        "cov_rate_hz = '20 Hz'\n")
_PROC = "[imu]\nformat = 'psins_mat'\npath = 'x.mat'\n"


def test_no_concept_has_two_canonical_names():
    """Issue 23 item 3: the four concepts the languages used to name differently have one key
    in both; the old names are migration lines of both languages to that key."""
    from deepnav.scenarios.keys import MIGRATION, section_keys
    for sec, name, olds in ONE_NAME:
        for lang in ("scenario", "process"):
            rows = section_keys(lang, sec)
            assert name in rows, (lang, sec, name)
            for old in olds:
                assert old not in rows, (lang, sec, old)
                assert MIGRATION[(lang, sec, old)] == name, (lang, sec, old)
        assert section_keys("scenario", sec)[name].dimension == section_keys("process", sec)[name].dimension
    # in general: a key of one language is never an old name in the other (a second name of
    # its concept), and no two rows of a section set the same attribute of its model
    for (lang, sec, old), new in MIGRATION.items():
        for other in ("scenario", "process"):
            assert old not in section_keys(other, sec), (other, sec, old, "an old name elsewhere")
    for lang in ("scenario", "process"):
        for sec in {r.section for r in (SK if lang == "scenario" else PK)}:
            attrs = [r.attr for r in section_keys(lang, sec).values()]
            assert len(attrs) == len(set(attrs)), (lang, sec)
    # [filter.tuning] pr_sigma / prr_sigma (what the filter assumes) are other keys of another section
    assert section_keys("scenario", "filter.tuning")["pr_sigma"].attr == "pr_sigma"
    assert section_keys("scenario", "gnss")["pr_sigma"].attr == "pr_sigma_m"


def test_old_names_load_as_the_new_ones(tmp_path):
    p = tmp_path / "a.toml"
    p.write_text('extends = "paper"\n' + _NEW)
    new = load_scenario(p)
    p.write_text('extends = "paper"\n' + _OLD)
    assert load_scenario(p) == new
    assert (new.gnss.errors.pr_sigma_m, new.gnss.errors.prr_sigma_m_s) == (pytest.approx(0.4), pytest.approx(0.05))
    assert (new.filter_mode, new.filter.cov_rate_hz) == ("loose", 20.0)
    p.write_text(_PROC + _NEW)
    new = load_process_config(p)
    p.write_text(_PROC + _OLD)
    assert load_process_config(p) == new
    assert (new.gnss.pr_sigma, new.gnss.prr_sigma) == (pytest.approx(0.4), pytest.approx(0.05))
    assert (new.filter.coupling, new.filter.cov_rate) == ("loose", 20.0)


@pytest.mark.parametrize("sec, name, old", [(s, n, o[0]) for s, n, o in ONE_NAME])
def test_a_file_giving_the_old_and_the_new_name_is_refused(tmp_path, sec, name, old):
    from typer.testing import CliRunner

    from deepnav.cli.main import app
    value = {"pr_sigma": "2", "prr_sigma": "0.1", "coupling": "'loose'", "cov_rate": "10"}[name]
    body = f"[{sec}]\n{name} = {value}\n{old} = {value}\n"
    for argv, text, want in (
            (["simulate"], 'extends = "paper"\n' + body,
             f"[{sec}]: key '{old}': alias of '{name}', which is given too"),
            (["process"], _PROC + body, f"{sec}.{old}")):
        p = tmp_path / "both.toml"
        p.write_text(text)
        r = CliRunner().invoke(app, argv + [str(p), "-o", str(tmp_path / "out")])
        err = [ln for ln in r.stderr.splitlines() if ln.strip()]
        lines = [ln for ln in err if ln.startswith("error:")]
        assert r.exit_code == 2 and len(lines) == 1, (argv, r.exit_code, err, r.exception)
        assert want in lines[0] and f"alias of '{name}'" in lines[0], (argv, lines[0])
        assert not any("Traceback" in ln for ln in err) and not (tmp_path / "out").exists()


def test_clk_sigma_takes_units(tmp_path):
    sc = _filter_clk(tmp_path, "[filter]\nclk_sigma = ['0.1 km', '50 cm']\n".replace("'50 cm'", "2"))
    assert sc.filter.clk_sigma == (100.0, 2.0)
    with pytest.raises(ScenarioError, match=r"\[filter\]: key 'clk_sigma': \[1\]: unit 'm' is not a unit of speed"):
        _filter_clk(tmp_path, "[filter]\nclk_sigma = [30, '1 m']\n")
    with pytest.raises(ScenarioError, match="expected a list of 2 quantities"):
        _filter_clk(tmp_path, "[filter]\nclk_sigma = 30\n")


def test_choices_are_accepted_and_other_values_refused_naming_the_key(tmp_path):
    for r in SK + PK:
        if not r.choices:
            continue
        if r.language == "scenario":
            text, err = (lambda v: _scenario_text(r.section, r.name, v)), (lambda t: _scenario_error(tmp_path, t))
        else:
            text, err = (lambda v: _process_text(r.section, r.name, v)), (lambda t: _process_error(tmp_path, t))
        for c in r.choices:                 # a choice may need other keys, but is never itself refused
            msg = err(text(f"'{c}'"))
            assert f"key '{r.name}'" not in msg and f"'{r.section}.{r.name}'" not in msg, (r.path, c, msg)
        msg = err(text("'zz?'"))
        assert msg and r.name in msg, (r.path, msg)


# ----------------------------------------------------------------------------- one key table
def test_every_key_of_both_languages_has_unit_range_and_doc():
    """The issue's check: a numeric key without a unit or a range, a choice key without its
    choices, a key without a meaning or of an unknown kind fails here, naming the row."""
    from deepnav.scenarios.keyrow import DIMS, PLAIN_KINDS
    for r in SK + PK:
        assert r.kind in DIMS or r.kind == "mixed" or r.kind in PLAIN_KINDS, (r.language, r.path, r.kind)
        assert r.meaning.strip(), (r.language, r.path, "no meaning")
        if r.kind in DIMS:
            assert r.unit is not None and r.unit in UNITS[r.kind], (r.language, r.path, r.unit)
        elif r.kind == "mixed":
            assert r.dims and all(d in UNITS and u in UNITS[d] for d, u in r.dims), (r.language, r.path)
        elif r.kind in ("float", "number"):
            assert r.unit, (r.language, r.path, "a plain number states its SI unit ('1': dimensionless)")
        else:
            assert r.unit is None, (r.language, r.path)
        if r.numeric:
            assert r.range is not None and r.range_text(), (r.language, r.path, "no range")
        else:
            assert r.range is None, (r.language, r.path)
        if r.kind == "str":
            assert r.choices, (r.language, r.path, "a 'str' key lists its choices (free text: 'text')")
        else:
            assert not r.choices, (r.language, r.path)


def test_no_module_of_scenarios_imports_process():
    """The scenario layer sits below the processing layer (docs: layers only import downward)."""
    pkg = ROOT / "src" / "deepnav" / "scenarios"
    bad = []
    for f in sorted(pkg.rglob("*.py")):
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"), str(f))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                mod = node.module or ""
                names = [("deepnav." if node.level == 2 else "deepnav.scenarios." if node.level == 1 else "") + mod]
                if node.level == 2 and not mod:          # from .. import process
                    names = [f"deepnav.{a.name}" for a in node.names]
            bad += [f"{f.relative_to(ROOT)}:{node.lineno}: {n}" for n in names
                    if n == "deepnav.process" or n.startswith("deepnav.process.")]
    assert not bad, bad


def _same(a, b) -> bool:
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) or isinstance(b, float):
        return isinstance(a, (int, float)) and isinstance(b, (int, float)) and math.isclose(a, b, rel_tol=1e-9,
                                                                                             abs_tol=1e-300)
    return a == b


def _check_defaults(rows: dict, cls, skip=()):
    """Each row's default (SI) is the field default of dataclass ``cls``; returns the fields
    of ``cls`` without a row."""
    import dataclasses

    from deepnav.scenarios.keyrow import REQUIRED, Doc
    missing = []
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        if f.name not in rows:
            missing.append(f.name)
            continue
        r = rows[f.name]
        want = f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else dataclasses.MISSING)
        if want is dataclasses.MISSING:
            assert r.default is REQUIRED, (r.path, "required in the model")
        elif not isinstance(r.default, Doc):
            assert _same(r.default_si, want), (r.language, r.path, r.default_si, want)
    return missing


def test_the_tables_defaults_are_the_models():
    from deepnav.estimation.engine import FilterConfig
    from deepnav.gnss.observables import GnssErrorConfig
    from deepnav.io.imu_readers import ImuLayout
    from deepnav.process import config as C
    from deepnav.scenarios.keys import section_keys
    from deepnav.scenarios.model import GnssSetup
    from deepnav.trajectory import segments as S
    from deepnav.trajectory.ballistic import AngleStep, BallisticParams, Stage

    def rows(lang, sec):            # by the model's attribute (a row's field=, else its name)
        return {r.attr: r for r in section_keys(lang, sec).values()}
    sc = "scenario"
    assert not _check_defaults(rows(sc, "trajectory.ballistic"), BallisticParams)
    assert not _check_defaults(rows(sc, "trajectory.ballistic.stages[]"), Stage)
    for ax in ("pitch", "yaw", "roll"):
        assert not _check_defaults(rows(sc, f"trajectory.ballistic.{ax}_steps[]"), AngleStep)
    for typ in ("straight", "accelerate", "turn", "climb", "maneuver", "walk"):
        assert not _check_defaults(rows(sc, f"trajectory.segments.legs[type={typ}]"), getattr(S, typ.capitalize()))
    assert not _check_defaults(rows(sc, "gnss"), GnssSetup, skip=("errors",))
    assert not _check_defaults(rows(sc, "gnss"), GnssErrorConfig, skip=("clock",))
    assert not _check_defaults(rows(sc, "filter"), FilterConfig, skip=("layout",))
    pr = "process"
    assert not _check_defaults(rows(pr, "imu"), C.ImuSource, skip=("layout", "time_offset_auto"))
    assert not _check_defaults(rows(pr, "imu.layout"), ImuLayout, skip=("g_unit",))
    assert not _check_defaults(rows(pr, "gnss"), C.GnssSource)
    assert not _check_defaults(rows(pr, "init"), C.InitConfig)
    assert not _check_defaults(rows(pr, "filter"), C.FilterSettings)
    assert not _check_defaults(rows(pr, "outage"), C.OutageConfig)
    run = _check_defaults(rows(pr, "run"), C.ProcessConfig)
    assert set(run) == {"imu", "gnss", "init", "filter", "outage", "source", "grade", "explicit"}, run
    assert rows(pr, "imu")["grade"].default == C.ProcessConfig.__dataclass_fields__["grade"].default


def test_the_builders_defaults_are_the_tables(tmp_path):
    """A scenario file with no key is the builder's defaults: those of the table."""
    from deepnav.scenarios.keys import default
    p = tmp_path / "empty.toml"
    p.write_text("")
    sc = load_scenario(p)
    d = lambda sec, k: default("scenario", sec, k)     # noqa: E731
    assert (sc.name, sc.description, sc.seed, sc.duration) == tuple(
        d("scenario", k) for k in ("name", "description", "seed", "duration"))
    assert (sc.trajectory_kind, sc.imu_rate, sc.trajectory_format) == (
        d("trajectory", "kind"), d("trajectory", "rate"), d("trajectory", "format"))
    assert (sc.imu_grade, sc.filter_mode, sc.mc_runs, sc.mc_workers) == (
        d("imu", "grade"), d("filter", "coupling"), d("montecarlo", "runs"), d("montecarlo", "workers"))
    from deepnav.estimation.layout import StateLayout
    assert sc.filter.layout == StateLayout.preset(d("filter", "layout"))
    assert sc.extends_chain == (str(p.resolve()),)


def test_choices_are_the_registries():
    from deepnav.estimation.layout import LAYOUT_PRESETS
    from deepnav.imu.grades import IMU_GRADES
    from deepnav.process.presets import GRADES, PLATFORMS
    from deepnav.scenarios.keys import key
    from deepnav.trajectory.from_file import FORMATS
    assert key("scenario", "imu", "grade").choices == tuple(IMU_GRADES)
    assert set(key("scenario", "filter", "layout").choices) == set(LAYOUT_PRESETS)
    assert set(key("process", "filter", "layout").choices) <= set(LAYOUT_PRESETS)
    assert key("scenario", "trajectory", "format").choices == FORMATS
    assert set(key("process", "imu", "grade").choices) == set(GRADES)
    assert set(key("process", "run", "platform").choices) == set(PLATFORMS)
    from deepnav.gnss.freq_policy import FREQ_CHOICES
    assert key("process", "gnss", "freq").choices == FREQ_CHOICES


def test_migration_maps_old_names_to_keys_of_the_table():
    from deepnav.scenarios.keys import MIGRATION, section_keys
    for (lang, sec, old), new in MIGRATION.items():
        assert new in section_keys(lang, sec), (lang, sec, new)
        assert old not in section_keys(lang, sec), (lang, sec, old, "an old name is not also a key")
    md = markdown()
    assert "## Migration table" in md and "| scenario | `[gnss]` | `pr_sigma_m` | `pr_sigma` |" in md
