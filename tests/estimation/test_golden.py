"""Golden outputs of the filter engine: bit-identical results across refactors.

The arrays in ``golden/engine_golden.npz`` were produced by the code *before* the engine
refactor of issue 23 (commit 28f8076: the 76-parameter ``run_filter``) and are held
against the code *after* it; that is their whole purpose: a reorganisation of the
kernels (named bundles, slot constants, compiled steps) must not change a single bit
of any output. The cases, run from the inputs stored in the same file (so a change of
the simulation does not move them): tight coupling in the launch frame (closed loop,
open loop, chunked session, Huber weighting with outliers, an inter-system-bias block,
the gyro_g_sens block), tight in ECEF with a lever arm and irregular sample intervals,
loose coupling (per-component sigmas, full covariances with a lever arm), recording
passes (tight with lever arm + RTS smoother, loose diagonal, constraints merged with
loose fixes), ZUPT/ZARU/NHC constraints on a static IMU, and the UKF.

A deliberate change of the filter's numbers regenerates the file with
``golden/make_golden.py`` in the same commit, which says why.
"""
import importlib.util
import os

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
_spec = importlib.util.spec_from_file_location("make_golden", os.path.join(HERE, "golden", "make_golden.py"))
mg = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(mg)


@pytest.fixture(scope="module")
def golden():
    with np.load(mg.GOLDEN) as d:
        inp, out = mg.split(d)
    return inp, out, mg.run_cases(inp)


def test_golden_file_is_small_and_complete(golden):
    inp, out, now = golden
    assert os.path.getsize(mg.GOLDEN) < 2e6
    assert sorted(now) == sorted(out)
    for c in out:
        assert sorted(now[c]) == sorted(out[c]), c


CASES = ("tight_l", "tight_l_openloop", "tight_e_lever_dt", "tight_l_huber", "loose_e_sigma", "loose_e_cov_lever",
         "recorded_tight", "recorded_tight_smoothed", "recorded_loose", "ukf_l", "tight_isb", "tight_gg",
         "tight_l_chunked", "constrained", "constrained_recorded")


@pytest.mark.parametrize("case", CASES)
def test_bit_identical(golden, case):
    _, out, now = golden
    for f, a in out[case].items():
        b = now[case][f]
        assert a.dtype == b.dtype and a.shape == b.shape, (case, f, a.dtype, b.dtype, a.shape, b.shape)
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), (case, f, np.nanmax(np.abs(a - b)))


def test_cases_are_not_trivial(golden):
    """The cases exercise what they claim: measurements accepted, outliers down-weighted,
    constraints applied, the ISB and G_g states moving."""
    _, out, _ = golden
    for c in ("tight_l", "tight_e_lever_dt", "loose_e_sigma", "loose_e_cov_lever", "ukf_l", "tight_isb"):
        assert out[c]["nmeas"].sum() > 10, c
    assert not np.array_equal(out["tight_l"]["r"], out["tight_l_huber"]["r"])
    assert (out["constrained"]["cons_kind"] & 4).any() and out["constrained"]["cons_acc"].any()
    assert np.abs(out["tight_isb"]["isb"][-1, 2]) > 1.0
    assert np.abs(out["tight_gg"]["gsens"][-1]).max() > 0.0
    assert np.abs(out["tight_l_openloop"]["x"][-1]).max() > 0.0
