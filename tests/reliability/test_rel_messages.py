"""Errors name the file that is wrong, never the config that pointed at it, and never a
Python exception type (issue 21 item 8): a bad ephemeris row inside a PSINS ``.mat`` (was
``error: CONFIG.toml: ValueError: eccentricity 2.0 outside [0, 0.9)``), a directory given as
``imu.path`` (was ``file not found``)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "process_psins_vehicle.toml"


def _psins_config(tmp_path, rel, mat: Path, name="psins_bad.toml"):
    txt = EXAMPLE.read_text().replace('"../../shared/data/psins-vehicle/insgpseo_tc.mat"', f'"{mat}"')
    assert str(mat) in txt
    p = tmp_path / name
    p.write_text(txt.replace("plots = true", "plots = false"))
    return p


def _process(cfg, out, capsys):
    from deepnav.cli.process import process_command
    code = process_command(cfg, out)
    return code, [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]


@pytest.mark.parametrize("col,val,word", [("e", 2.0, "eccentricity"), ("sqrt_a", np.nan, "sqrtA"),
                                         ("cus", 0.01, "Cus")])
def test_psins_mat_bad_ephemeris_names_the_mat(tmp_path, rel, capsys, col, val, word):
    import scipy.io

    from deepnav.io.psins import EPHS_COLUMNS
    src = rel.need((rel.DATA / "psins-vehicle" / "insgpseo_tc.mat").resolve())
    m = {k: v for k, v in scipy.io.loadmat(src).items() if not k.startswith("__")}
    m["ephs"] = np.array(m["ephs"], float)
    m["ephs"][4, EPHS_COLUMNS.index(col)] = val
    mat = tmp_path / "vehicle_bad.mat"
    scipy.io.savemat(mat, m)
    code, err = _process(_psins_config(tmp_path, rel, mat), tmp_path / "out", capsys)
    rel.assert_refused(code, err, tmp_path / "out", "vehicle_bad.mat", "ephs row 5", word)
    assert "psins_bad.toml" not in err[0] and "Error:" not in err[0]


def test_directory_as_imu_path(tmp_path, rel, capsys):
    (tmp_path / "imudir").mkdir()
    code, err = _process(_psins_config(tmp_path, rel, tmp_path / "imudir"), tmp_path / "out", capsys)
    rel.assert_refused(code, err, tmp_path / "out", "imudir", "is a directory")
    assert "not found" not in err[0]
