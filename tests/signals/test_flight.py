"""The shared real flight recording (IFEN SX-NSR, 2-bit real IF, 20.48 MHz, 107 ms):
acquisition, Dopplers against the broadcast-ephemeris prediction, coarse-time fix."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"


def data_path(*parts):
    p = DATA.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"real test data not available: {p} (expected ../shared/data beside the project)")
    return p


FS = 20.48e6
FIF = 5499998.47412109
REF_R = np.array([3839479.7, 721777.3, 5025349.9])
REF_V = np.array([18.19, -79.33, -11.43])
WEEK, SOW = 1672, 391558.1


@pytest.fixture(scope="module")
def flight():
    from deepnav.gnss.rinex_nav import read_rinex_nav
    from deepnav.signals.frontend import read_samples
    d = data_path("if-flight-2012-01-26")
    rec = read_samples(d / "sxnsr_flight.stream", "sxnsr2", FS, FIF)
    nav = read_rinex_nav(d / "sxnsr_flight.12n")
    return rec, nav


@pytest.fixture(scope="module")
def plain(flight):
    from deepnav.signals.acquisition import AcqConfig, acquire
    rec, _ = flight
    return acquire(rec, AcqConfig(coherent_ms=1, noncoherent=10, p_fa=1e-3))


@pytest.fixture(scope="module")
def prediction(flight):
    from deepnav.signals.snapshot import predict
    _, nav = flight
    return predict(nav, [f"G{p:02d}" for p in range(1, 33)], WEEK, SOW, REF_R, REF_V)


def test_reader_shape_and_levels(flight):
    rec, _ = flight
    assert rec.samples.size == 548000 * 4
    assert set(np.unique(rec.samples).tolist()) == {-2.0, -1.0, 0.0, 1.0}
    assert rec.duration_s == pytest.approx(0.107031, abs=1e-5)


def test_plain_search_finds_the_strong_satellites(plain, prediction):
    det = set(plain.prn[plain.detected].tolist())
    visible = {i + 1 for i in range(32) if prediction.valid[i] and prediction.el[i] > 0}
    high = {i + 1 for i in range(32) if prediction.valid[i] and prediction.el[i] > np.deg2rad(15)}
    assert 8 <= len(det) <= 10                      # README: "about nine"
    assert high <= det                               # every satellite above 15 deg
    assert det <= visible                            # no detection below the horizon (no false alarm)


def test_dopplers_match_prediction(plain, prediction):
    d = plain.detected
    resid = plain.doppler_hz[d] - prediction.doppler_hz[plain.prn[d] - 1]
    drift = np.median(resid)
    assert 0.0 < drift < 200.0                       # a common receiver-clock drift (+62 Hz here)
    assert np.max(np.abs(resid - drift)) < 50.0      # spec; measured max 1.6 Hz
    assert np.max(np.abs(resid - drift)) < 5.0


def test_aided_long_search_finds_the_low_satellites(flight, plain, prediction):
    """Predicted visible (elevation 1-5 deg) but below the plain threshold: a 100-ms search
    around the predicted Doppler (+ the drift from the strong satellites) detects them."""
    from deepnav.signals.acquisition import AcqConfig, acquire
    rec, _ = flight
    d = plain.detected
    drift = np.median(plain.doppler_hz[d] - prediction.doppler_hz[plain.prn[d] - 1])
    missed = [p for p in range(1, 33) if prediction.valid[p - 1] and prediction.el[p - 1] > 0
              and p not in set(plain.prn[d].tolist())]
    assert sorted(missed) == [10, 12, 25]
    for p in missed:
        r = acquire(rec, AcqConfig(coherent_ms=1, noncoherent=100, prns=(p,), doppler_max_hz=500.0,
                                   doppler_center_hz=prediction.doppler_hz[p - 1] + drift))
        assert r.detected[0], p
        assert abs(r.doppler_hz[0] - prediction.doppler_hz[p - 1] - drift) < 50.0
        assert 30.0 < r.cn0_dbhz[0] < 38.0


@pytest.mark.parametrize("offset_enu,dt", [((0.0, 0.0, 0.0), 0.0), ((30e3, -40e3, 0.0), 2.0),
                                           ((-60e3, 80e3, 300.0), -2.0)])
def test_coarse_time_fix(flight, plain, offset_enu, dt):
    """Snapshot fix from the code phases alone, approximate position 0 / 50 / 100 km away and
    time 2 s off: within 100 m of the documented reference (measured 7.4 m, rms 2.0 m)."""
    from deepnav.signals.snapshot import coarse_time_fix, ecef_offset
    _, nav = flight
    d = plain.detected
    sats = [f"G{p:02d}" for p in plain.prn[d]]
    fx = coarse_time_fix(nav, sats, plain.code_phase_chips[d], WEEK, SOW + dt, ecef_offset(REF_R, *offset_enu))
    err = np.linalg.norm(fx.r_e - REF_R)
    assert fx.checked and fx.rms_m < 10.0
    assert err < 100.0
    assert err < 20.0
    # the solved receive time does not depend on the approximate one
    assert fx.sow == pytest.approx(391558.0689, abs=2e-3)


def test_coarse_time_fix_far_start_needs_grid(flight, plain):
    """300 km off: the direct start may fix wrong integers (then its residuals say so); the
    grid start finds the right solution."""
    from deepnav.signals.snapshot import coarse_time_fix, ecef_offset
    _, nav = flight
    d = plain.detected
    sats = [f"G{p:02d}" for p in plain.prn[d]]
    far = ecef_offset(REF_R, 250e3, -170e3, 0.0)
    g = coarse_time_fix(nav, sats, plain.code_phase_chips[d], WEEK, SOW, far, grid_radius_m=330e3,
                        grid_step_m=110e3)
    assert g.checked and np.linalg.norm(g.r_e - REF_R) < 100.0
    direct = coarse_time_fix(nav, sats, plain.code_phase_chips[d], WEEK, SOW, far)
    assert (np.linalg.norm(direct.r_e - REF_R) < 100.0) == direct.checked


def test_wrong_sampling_rate_finds_nothing(flight):
    """Declared 16.368 MHz for a 20.48 MHz file: no detection, hence no fix."""
    from deepnav.signals.acquisition import AcqConfig, acquire
    from deepnav.signals.frontend import read_samples
    rec, _ = flight
    bad = read_samples(data_path("if-flight-2012-01-26", "sxnsr_flight.stream"), "sxnsr2", 16.368e6, 4.092e6)
    r = acquire(bad, AcqConfig(prns=(1, 13, 17, 20, 23, 32)))
    assert not r.detected.any()


def test_wrong_format_finds_nothing_or_errors(tmp_path):
    from deepnav.io.errors import InputError
    from deepnav.signals.acquisition import AcqConfig, acquire
    from deepnav.signals.frontend import read_samples
    p = data_path("if-flight-2012-01-26", "sxnsr_flight.stream")
    bad = read_samples(p, "int8", FS, FIF)                        # 1 sample a byte instead of 4
    r = acquire(bad, AcqConfig(prns=(1, 13, 17, 20, 23, 32)))
    assert not r.detected.any()
    odd = tmp_path / "odd.bin"
    odd.write_bytes(p.read_bytes()[:1001])
    with pytest.raises(InputError, match="multiple of 2 bytes"):
        read_samples(odd, "int16", FS, FIF)
    with pytest.raises(InputError, match="fif"):
        read_samples(p, "sxnsr2", FS, 12e6)


@pytest.mark.slow
def test_cli_acquire_flight(tmp_path):
    from deepnav.cli.main import app
    d = data_path("if-flight-2012-01-26")
    out = tmp_path / "acq"
    approx = REF_R + np.array([20e3, -30e3, 10e3])
    args = ["acquire", str(d / "sxnsr_flight.stream"), "--format", "sxnsr2", "--fs", str(FS), "--fif", str(FIF),
            "--nav", str(d / "sxnsr_flight.12n"), "--approx", ",".join(f"{v:.1f}" for v in approx),
            "--time", f"{WEEK}:{SOW + 1.5}", "-o", str(out)]
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    lines = (out / "acquisition.csv").read_text().splitlines()
    assert lines[0].startswith("prn,doppler_hz,code_phase_chips,cn0_dbhz,metric,detected")
    assert sum(",True," in x for x in lines[1:]) == 12
    snap = json.loads((out / "snapshot.json").read_text())
    assert np.linalg.norm(np.array([snap["x_m"], snap["y_m"], snap["z_m"]]) - REF_R) < 100.0
    # wrong sampling rate: explicit "no satellite", no snapshot
    out2 = tmp_path / "bad"
    args2 = args[:]
    args2[args2.index("--fs") + 1] = "16.368e6"
    args2[args2.index("--fif") + 1] = "4.092e6"
    args2[args2.index("-o") + 1] = str(out2)
    r2 = CliRunner().invoke(app, args2)
    assert r2.exit_code == 0, r2.output
    assert "no satellite found above threshold" in r2.output
    assert not (out2 / "snapshot.json").exists()


def test_cli_bad_input_one_error_line(tmp_path):
    from deepnav.cli.main import app
    p = data_path("if-flight-2012-01-26", "sxnsr_flight.stream")
    out = tmp_path / "x"
    r = CliRunner().invoke(app, ["acquire", str(p), "--format", "bogus", "--fs", "20.48e6", "--fif", "5.5e6",
                                 "-o", str(out)])
    assert r.exit_code == 2
    assert "error:" in r.output and "unknown sample format" in r.output
    assert "Traceback" not in r.output and not out.exists()
    r = CliRunner().invoke(app, ["acquire", str(p), "--format", "sxnsr2", "--fs", "20.48e6", "--fif", "5.5e6",
                                 "--nav", str(p.parent / "sxnsr_flight.12n"), "-o", str(out)])
    assert r.exit_code == 2 and "go together" in r.output and not out.exists()


def test_short_tracking_on_the_samples(flight, plain):
    """Sample-level channels (FLL-assisted 2nd-order PLL 25 Hz -- wide, to settle within the
    107 ms; 15 Hz is still pulling in at the end -- carrier-aided DLL 2 Hz) started from the
    acquisition track all nine plain-search satellites: over the last 40 ms the phase-lock
    indicator NBD/NBP exceeds 0.8 (measured 0.96-1.00), the C/N0 of the last 60 ms agrees with the
    acquisition estimate within 2 dB, and the NCO Doppler stays within 10 Hz of the
    acquisition's refined Doppler (the aircraft's LOS acceleration is far below 1 Hz/0.1 s)."""
    from deepnav.signals.sample_channel import SampleChannels
    from deepnav.tracking.channel import LoopConfig
    rec, _ = flight
    d = plain.detected
    from deepnav.tracking.discriminators import phase_lock_indicator
    cfg = LoopConfig(T=1e-3, pll_order=2, pll_bn_hz=25.0, fll_order=1, fll_bn_hz=10.0, dll_order=1,
                     dll_bn_hz=2.0, spacing_chips=1.0)
    o = SampleChannels(rec, plain.prn[d], plain.code_phase_chips[d], plain.doppler_hz[d], cfg).run(107)
    assert o.IP.shape[0] >= 106
    last = slice(-60, None)
    blk = lambda a: np.moveaxis(a[-40:].reshape(2, 20, -1), 1, -1)          # two 20-ms blocks
    pli = phase_lock_indicator(blk(o.IP), blk(o.QP)).mean(axis=0)
    assert np.all(pli > 0.8), pli
    cn0 = o.cn0_dbhz(1e-3, last=60)
    assert np.all(np.abs(cn0 - plain.cn0_dbhz[d]) < 2.0), (cn0, plain.cn0_dbhz[d])
    assert np.all(np.abs(o.doppler_hz[-1] - plain.doppler_hz[d]) < 10.0)
    assert np.all(np.abs(np.mean(o.ec_chips[last], axis=0)) < 0.1)


def test_coarse_time_fix_excludes_a_false_satellite(flight, plain):
    """A false acquisition (PRN 29, below the horizon, with a made-up code phase) added to
    the nine: the residual check fails, the satellite is excluded, the fix is the same."""
    from deepnav.signals.snapshot import coarse_time_fix
    _, nav = flight
    d = plain.detected
    sats = [f"G{p:02d}" for p in plain.prn[d]] + ["G29"]
    cps = list(plain.code_phase_chips[d]) + [844.9]
    fx = coarse_time_fix(nav, sats, cps, WEEK, SOW, REF_R)
    assert fx.info["excluded"] == ["G29"]
    assert fx.checked and np.linalg.norm(fx.r_e - REF_R) < 20.0
    # without exclusion it is not accepted (never a fake fix)
    raw = coarse_time_fix(nav, sats, cps, WEEK, SOW, REF_R, max_exclusions=0)
    assert not raw.checked and raw.rms_m > 50.0
