"""The one frequency policy (deepnav.gnss.freq_policy) of `deepnav spp` and `deepnav process`."""
from __future__ import annotations

import dataclasses
import os
import warnings
from pathlib import Path

import pytest

from deepnav.gnss.freq_policy import FREQ_CHOICES, choose_freq, resolve_freq

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(os.environ.get("DEEPNAV_SHARED_DATA", ROOT.parent / "shared" / "data"))
STATION = DATA / "station-0759-2005-04-02"
UBX = DATA / "ubx-2025-08-28" / "gnss_1730.ubx"


def need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"shared real data not available: {path}")
    return path


def test_choose_freq_every_branch():
    assert FREQ_CHOICES == ("auto", "single", "dual")
    c = choose_freq("auto", dual_observed=True)
    assert not c.dual and "without a DCB table" in c.reason          # the default: single
    assert not choose_freq("auto", dual_observed=False).dual
    assert choose_freq("auto", dual_observed=True, dcb=True).dual
    assert choose_freq("auto", dual_observed=True, precise=True).dual
    assert choose_freq("auto", dual_observed=True, smoothing=True).dual
    c = choose_freq("auto", dual_observed=True, no_model_systems="GE")
    assert c.dual and "no broadcast ionosphere model for GE" in c.reason
    assert not choose_freq("auto", dual_observed=False, dcb=True).dual      # nothing to combine
    assert not choose_freq("single", dual_observed=True, dcb=True).dual
    assert choose_freq("dual", dual_observed=True).dual
    assert c.text().startswith("dual (ionosphere-free")
    with pytest.raises(ValueError, match="auto, single, dual"):
        choose_freq("iono-free", dual_observed=True)


def _station():
    from deepnav.gnss.rinex_nav import read_rinex_nav
    from deepnav.gnss.rinex_obs import read_rinex_obs
    obs = read_rinex_obs(need(STATION / "07590920.05o"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        nav = read_rinex_nav(STATION / "07590920.05n")
    return obs, nav


def test_station_0759_default_is_single_frequency_at_its_accuracy(tmp_path):
    """C1 + P2 observed, no DCB table: the default is single frequency with Klobuchar and
    gives the single-frequency figure (0.93 m), not the ionosphere-free 3.38 m."""
    from deepnav.cli.spp import run_spp
    obs_p, nav_p = need(STATION / "07590920.05o"), STATION / "07590920.05n"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = run_spp(obs_p, nav_p, tmp_path / "a", plots=False)
        d = run_spp(obs_p, nav_p, tmp_path / "d", plots=False, freq="dual")
    assert s["freq"]["used"] == "single" and s["freq"]["requested"] == "auto"
    assert s["rms3d_vs_header_m"] == pytest.approx(0.93, abs=0.02)
    assert d["freq"]["used"] == "dual" and d["rms3d_vs_header_m"] > 3.0


def test_station_without_ionosphere_model_chooses_dual():
    """The data-driven branch: the same station with the Klobuchar coefficients removed
    from its navigation data (single frequency would carry the whole delay)."""
    obs, nav = _station()
    assert not resolve_freq("auto", obs, nav, "G").dual
    bare = dataclasses.replace(nav, iono={})
    c = resolve_freq("auto", obs, bare, "G")
    assert c.dual and "no broadcast ionosphere model for G" in c.reason
    assert resolve_freq("auto", obs, nav, "G", dcb=True).dual


def test_ubx_walk_default_is_single_frequency():
    """The u-blox walk (dual-frequency signals, BeiDou Klobuchar for every system): single."""
    from deepnav.gnss.ubx import read_ubx
    log = read_ubx(need(UBX))
    c = resolve_freq("auto", log.obs, log.nav, "GEC")
    assert not c.dual and "two frequencies observed" in c.reason


def test_process_and_spp_share_the_default():
    import inspect

    from deepnav.cli.spp import run_spp, spp_command
    from deepnav.process.config import GnssSource
    assert GnssSource.__dataclass_fields__["freq"].default == "auto"
    assert inspect.signature(run_spp).parameters["freq"].default == "auto"
    assert inspect.signature(spp_command).parameters["freq"].default.default == "auto"
