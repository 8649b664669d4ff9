"""[filter] output_rate_hz: the recorded output rows at their own rate, separate from the
covariance rate (cov_rate). The covariance is propagated on its own grid whatever the
output rate, so two runs differing only in the output rate give identical values
(bit for bit) at the samples they share, and the series have ``duration x rate + 1`` rows."""
from __future__ import annotations

import numpy as np
import pytest

from deepnav.pipeline import run
from deepnav.scenarios.config import ScenarioError, load_scenario

DUR = 30.0          # s, IMU at 200 Hz (the paper preset), GNSS at 1 Hz


def _scenario(tmp_path, name, filt):
    p = tmp_path / f"{name}.toml"
    p.write_text('extends = "paper"\n[scenario]\nduration = "30 s"\n[trajectory.ballistic]\nduration = "30 s"\n'
                 '[gnss]\nrate = "1 Hz"\n[filter]\n' + filt)
    return load_scenario(p)


def _same_at_common_rows(a, b):
    """a has the finer output grid; every row of b is a row of a."""
    ra, rb = a.result, b.result
    pos = np.searchsorted(ra.out_idx, rb.out_idx)
    assert np.array_equal(ra.out_idx[pos], rb.out_idx)
    for name in ("t", "r", "v", "C_nb", "clk", "params", "sigma", "x"):
        assert np.array_equal(getattr(ra, name)[pos], getattr(rb, name)), name
    for name in ("pos", "vel", "att", "params"):
        assert np.array_equal(a.errors[name][pos], b.errors[name]), name
    assert np.array_equal(ra.nis, rb.nis) and np.array_equal(ra.P_hist, rb.P_hist)   # same filter


def test_output_faster_than_covariance(tmp_path):
    slow = run(_scenario(tmp_path, "cov1", 'cov_rate = "1 Hz"\n'))                          # today's: out = cov
    fast = run(_scenario(tmp_path, "out10", 'cov_rate = "1 Hz"\noutput_rate_hz = "10 Hz"\n'))
    assert slow.result.t.size == DUR * 1 + 1 and fast.result.t.size == DUR * 10 + 1
    assert fast.errors["pos"].shape == (DUR * 10 + 1, 3)
    assert np.allclose(np.diff(fast.result.t), 0.1)
    _same_at_common_rows(fast, slow)
    # between covariance epochs the nominal solution moves (the vehicle flies) while the
    # 1-sigma is the last propagated one
    assert np.all(np.abs(np.diff(fast.result.r[:11, 2])) > 0)
    assert np.array_equal(fast.result.sigma[11:20], np.repeat(fast.result.sigma[10:11], 9, axis=0))


def test_output_slower_than_covariance(tmp_path):
    fast = run(_scenario(tmp_path, "cov10", 'cov_rate = "10 Hz"\n'))
    slow = run(_scenario(tmp_path, "out1", 'cov_rate = "10 Hz"\noutput_rate_hz = "1 Hz"\n'))
    assert fast.result.t.size == DUR * 10 + 1 and slow.result.t.size == DUR * 1 + 1
    _same_at_common_rows(fast, slow)


@pytest.mark.parametrize("value, words", [("0", "must be finite and in (0, 200] Hz"),
                                          ("'400 Hz'", "must be finite and in (0, 200] Hz"),
                                          ("'1 m'", "'m' is not a unit of frequency")])
def test_output_rate_out_of_range_is_refused(tmp_path, value, words):
    p = tmp_path / "bad.toml"
    p.write_text(f'extends = "paper"\n[filter]\noutput_rate_hz = {value}\n')
    with pytest.raises(ScenarioError) as e:
        load_scenario(p)
    assert words in str(e.value) and "bad.toml" in str(e.value) and "output_rate_hz" in str(e.value)


def test_stored_covariances_fall_on_output_rows(tmp_path):
    """The full-covariance history (1 Hz, for NEES) is stored only at samples that are both
    covariance epochs and output rows, whatever the output rate (analysis.consistency
    pairs each stored P with the error of the same row)."""
    ref = run(_scenario(tmp_path, "ref", 'cov_rate = "10 Hz"\n')).result          # P every 200 samples
    odd = run(_scenario(tmp_path, "odd", 'cov_rate = "10 Hz"\noutput_rate_hz = "30 Hz"\n')).result
    assert np.all(np.diff(odd.out_idx) == 7)                    # round(200 Hz / 30 Hz) samples per row
    assert np.all(np.isin(odd.P_idx, odd.out_idx)) and np.all(odd.P_idx % 20 == 0)
    assert np.all(np.diff(odd.P_idx) == 140)                    # lcm(20, 7) = 140 samples <= 1 s
    common, ia, ib = np.intersect1d(ref.P_idx, odd.P_idx, return_indices=True)
    assert common.size >= 4 and np.array_equal(ref.P_hist[ia], odd.P_hist[ib])
