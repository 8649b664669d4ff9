"""``deepnav deep --source samples`` (--fs, --bits, --agree-s): validation, the model
default untouched, and a short run on sample-level correlators whose agreement table is
judged against the physics stated in tests/deep/test_deep_samples.py and docs/deep.md.

Expected C/N0 difference (samples minus model) per satellite s, stated before measuring:
-10 log10(1 + kappa sum_{i != s} C_i / N0) (multiple-access interference of the other
visible satellites in the IF, kappa = 2 / (3 R_c)) - 0.55 dB (2-bit quantisation, theory at
the optimum threshold). Tolerances reused from tests/deep/test_deep_samples.py: mean over
satellites within 0.5 dB of the prediction, phase-jitter ratio 0.8-1.3.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from deepnav.cli.main import app

runner = CliRunner()
KAPPA = 2.0 / (3.0 * 1.023e6)     # s, BPSK-R(1) spectral separation coefficient
Q2_LOSS_DB = 0.55


@pytest.mark.parametrize("extra, words", [
    (["--source", "fpga"], ["--source", "fpga"]),
    (["--fs", "0"], ["--fs"]),
    (["--fs", "-5e6"], ["--fs"]),
    (["--fs", "nan"], ["--fs"]),
    (["--fs", "inf"], ["--fs"]),
    (["--fs", "3e6"], ["--fs", "4 R_c"]),                       # C/A main lobe does not fit at IF fs/4
    (["--fs", "5.00001e6"], ["T fs", "integers"]),              # 10 ms x fs = 50000.1 samples
    (["--fs", "4.0925e6", "--nav-modes", "unaided"], ["T fs", "unaided"]),   # 1 ms x fs = 4092.5
    (["--bits", "3"], ["--bits"]),
    (["--bits", "two"], ["--bits"]),
    (["--bits", "-1"], ["--bits"]),
    (["--nav-s", "1"], ["--nav-s", "2 s"]),
    (["--agree-s", "5"], ["--agree-s"]),
])
def test_bad_inputs_one_error_line_exit_2_nothing_written(tmp_path, extra, words):
    out = tmp_path / "o"
    args = ["deep", "-o", str(out), "--source", "samples", *extra]
    r = runner.invoke(app, args)
    assert r.exit_code == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), r.stderr
    assert all(w in lines[0] for w in words), lines[0]
    assert "Traceback" not in r.stdout + r.stderr
    assert not out.exists()


def test_bad_fs_is_an_error_with_the_model_source_too(tmp_path):
    r = runner.invoke(app, ["deep", "-o", str(tmp_path / "o"), "--fs", "-1"])
    assert r.exit_code == 2 and r.stderr.startswith("error: --fs") and not (tmp_path / "o").exists()


def test_bits_parsing():
    from deepnav.cli.deep import _sample_source
    from deepnav.deep import DeepConfig
    cfg = [DeepConfig(mode="aided")]
    assert _sample_source(5e6, "float", cfg).bits is None
    assert _sample_source(5e6, "0", cfg).bits is None
    s = _sample_source(5e6, "2", cfg)
    assert s.bits == 2 and s.fs == 5e6 and s.fif == 1.25e6       # IF fs/4: the sample tests' 1.25 MHz
    assert _sample_source(4.092e6, "1", cfg).bits == 1            # accepted (staircase: documented, not refused)


def test_model_default_passes_no_source(tmp_path, monkeypatch):
    """Default (and explicit) ``--source model``: the navigation study is called exactly as
    before (no source), nothing sample-related enters results.json."""
    import deepnav.deep as dp
    calls = []

    def spy(sc, **kw):
        calls.append(kw)
        return {"n_seeds": kw["n_seeds"], "modes": {}}, {}
    monkeypatch.setattr(dp, "navigation_study", spy)
    for extra in ([], ["--source", "model"]):
        out = tmp_path / f"m{len(extra)}"
        r = runner.invoke(app, ["deep", "-o", str(out), "--seeds", "1", "--nav-s", "600",
                                "--skip", "dynamics,threshold,federated,gsens", *extra])
        assert r.exit_code == 0, r.stderr
        res = json.loads((out / "results.json").read_text())
        assert set(res) == {"scenario", "seeds", "navigation"}
    assert len(calls) == 2
    for kw in calls:
        assert "source" not in kw and kw["t_end"] == 600.0 and kw["n_seeds"] == 1


def _predicted_diff_db(sats, t_from, t_end):
    """Independent prediction per satellite name (module doc) from the simulation of seed 1
    (the agreement run's), mean over the table epochs in (t_from, t_end]."""
    from deepnav import deep
    from deepnav.scenarios.config import load_scenario
    tb = deep.simulate_deep(load_scenario("paper"), 1, t_end=t_end + 1.0).table
    t = np.arange(tb.n_epochs) / tb.rate_hz
    w = (t > t_from) & (t <= t_end)
    c = np.where(tb.visible[w], 10.0 ** (0.1 * tb.cn0_dbhz[w]), 0.0)
    names = [str(s) for s in tb.sats]
    out = {}
    for s in sats:
        k = names.index(s)
        mai = 10.0 * np.log10(1.0 + KAPPA * (c.sum(1) - c[:, k])).mean()
        out[s] = -(mai + Q2_LOSS_DB)
    return out


@pytest.mark.slow
def test_samples_short_run(tmp_path):
    """3-s navigation (aided, 1 seed) on 2-bit 5-MHz samples + the 8-s agreement: ~25 s."""
    out = tmp_path / "s"
    r = runner.invoke(app, ["deep", "-o", str(out), "--source", "samples", "--seeds", "1", "--nav-s", "3",
                            "--nav-modes", "aided", "--fs", "5e6", "--bits", "2", "--agree-s", "8"])
    assert r.exit_code == 0, r.stderr
    res = json.loads((out / "results.json").read_text())
    assert res["source"] == {"kind": "samples", "fs_hz": 5e6, "fif_hz": 1.25e6, "bits": 2, "block_s": 0.1}
    for st in ("dynamics", "threshold", "federated", "gsens"):
        assert set(res[st]) == {"skipped"} and "sample source" in res[st]["skipped"]
    nav = res["navigation"]["modes"]["aided"]
    run = nav["runs"][0]
    assert len(nav["runs"]) == 1 and run["reacq"] == 0 and run["slips"] == 0
    assert 0.0 < run["used_fraction"] <= 1.0
    # short span: the claims (windows to 600 s) are not evaluated, the span-independent errors are
    assert all(v["pass"] is None and math.isnan(v["p95"]) for v in nav["summary"].values())
    assert nav["errors_from_s"] == pytest.approx(1.5)
    # position / velocity error after the 1-s settle: the filter converged on these measurements
    # (model and samples agree at the 1-m, 0.01-m/s level in tests/deep/test_deep_samples.py)
    assert 0.0 < nav["pos_err_rms_m"] < 5.0 and 0.0 < nav["vel_err_rms_m_s"] < 0.5
    assert 0.0 < run["pr_err_rms_m"] < 5.0 and 0.0 < run["prr_err_rms_m_s"] < 0.5
    assert (out / "navigation.png").exists() and not (out / "threshold.png").exists()

    a = res["agreement"]
    assert a["mode"] == "aided" and a["window_s"] == [4.5, 8.0] and a["bits"] == 2
    assert a["same_allocation"] and a["channels_excluded"] == 0 and len(a["satellites"]) >= 4
    for src in ("model", "samples"):
        assert a[src]["lock_kept"] and a[src]["reacq"] == 0 and a[src]["slips"] == 0
    pred = _predicted_diff_db(a["satellites"], 4.5, 8.0)
    d = np.array([v["diff_db"] for v in a["satellites"].values()])
    p = np.array([pred[s] for s in a["satellites"]])
    assert np.all(np.isfinite(d))
    # the table's prediction is the independent one (epoch grids differ by one 10-ms epoch)
    np.testing.assert_allclose([v["predicted_diff_db"] for v in a["satellites"].values()], p, atol=0.02)
    assert -1.4 < p.mean() < -0.9                   # MAI 0.5-0.7 dB (9 satellites) + 0.55 dB
    assert abs(d.mean() - p.mean()) < 0.5, (d, p)
    assert a["cn0_diff_mean_db"] == pytest.approx(d.mean())
    assert 0.8 < a["phase_jitter"]["ratio"] < 1.3, a["phase_jitter"]
    assert "model vs samples" in r.stdout and "navigation on IF samples" in r.stdout
