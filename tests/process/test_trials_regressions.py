"""Regressions of the new-user trials on the real recordings (docs/trials.md, helper H7).

Each test names the trial it guards. Real-data tests read ../shared/data and skip when
it is absent; the perturbed copies are made in tmp_path (never in the repository)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deepnav.io.errors import InputError

DATA = (Path(__file__).resolve().parents[2] / ".." / "shared" / "data").resolve()
PSINS = DATA / "psins-vehicle" / "insgpseo_tc.mat"
DRIVE = DATA / "drive-0708"
G0 = 9.80665


def _need(p: Path):
    if not p.exists():
        pytest.skip(f"real data not found: {p} (../shared/data absent)")


# ------------------------------------------------------------------ unit plausibility
def _static_csv(tmp_path, gyro_deg_s=(0.2, -0.1, 0.05), n=3000, rate=100.0, seed=1):
    """A still IMU, 30 s at 100 Hz: accelerometer [0, 0, -1] g + 2 mg noise, gyro a
    constant offset in deg/s + 0.02 deg/s noise; columns in deg/s and g."""
    rng = np.random.default_rng(seed)
    t = 400000.0 + np.arange(n) / rate
    f = np.array([0.0, 0.0, -1.0]) + 0.002 * rng.standard_normal((n, 3))
    w = np.asarray(gyro_deg_s) + 0.02 * rng.standard_normal((n, 3))
    p = tmp_path / "imu.csv"
    with open(p, "w") as fh:
        fh.write("t,gx,gy,gz,ax,ay,az\n")
        for k in range(n):
            fh.write(f"{t[k]:.4f},{w[k, 0]:.5f},{w[k, 1]:.5f},{w[k, 2]:.5f},{f[k, 0]:.5f},{f[k, 1]:.5f},"
                     f"{f[k, 2]:.5f}\n")
    return p


def _imu_source(tmp_path, csv, gyro_unit, accel_unit, extra=""):
    from deepnav.process import load_process_config
    toml = tmp_path / "p.toml"
    toml.write_text(f"""
[imu]
format = "csv"
path = "{csv.name}"
{extra}
[imu.layout]
kind = "rate"
gyro_unit = "{gyro_unit}"
accel_unit = "{accel_unit}"
time = "t"
time_scale = "gps_sow"
[gnss]
format = "rinex"
obs = "x.o"
nav = "x.n"
""")
    return load_process_config(toml).imu


def test_gyro_in_deg_s_declared_rad_s_is_refused(tmp_path):
    """Trial dg_rads: drive-0708's deg/s gyros declared rad/s ran to the end 150 km off
    with exit 0. Now an InputError naming the layout key, with the measured rate."""
    from deepnav.process.loading import load_imu
    csv = _static_csv(tmp_path)
    info = {}
    log = load_imu(_imu_source(tmp_path, csv, "deg/s", "g"), None, None, info)
    # right units: the quiet-window rate is the offset, |(0.2, -0.1, 0.05)| deg/s (closed form)
    expect = np.radians(np.linalg.norm([0.2, -0.1, 0.05]))
    assert info["imu_units_check"]["quiet_rate_rad_s"] == pytest.approx(expect, rel=0.05)
    assert info["imu_units_check"]["median_f_m_s2"] == pytest.approx(G0, rel=0.01)
    assert len(log) == 3000
    with pytest.raises(InputError) as ei:
        load_imu(_imu_source(tmp_path, csv, "rad/s", "g"), None, None, {})
    assert ei.value.field == "imu.layout.gyro_unit" and "imu.csv" in str(ei.value)
    assert "rad/s" in str(ei.value) and "\n" not in str(ei.value)


def test_accel_in_g_declared_m_s2_is_refused(tmp_path):
    from deepnav.process.loading import load_imu
    csv = _static_csv(tmp_path)
    with pytest.raises(InputError) as ei:
        load_imu(_imu_source(tmp_path, csv, "deg/s", "m/s^2"), None, None, {})
    assert ei.value.field == "imu.layout.accel_unit"
    # the median |f| of a still log in g read as m/s^2 is 1.0 "m/s^2" (x 9.81 would be gravity)
    assert "1 m/s^2" in str(ei.value) or "1.0" in str(ei.value)


def test_unit_check_can_be_switched_off(tmp_path):
    """``[imu] unit_check = false`` (a turntable, a spinning rig): the same mis-declared
    log loads, and the summary records that the check was skipped; the refusal message
    names the key."""
    from deepnav.process.loading import load_imu
    csv = _static_csv(tmp_path)
    with pytest.raises(InputError) as ei:
        load_imu(_imu_source(tmp_path, csv, "rad/s", "g"), None, None, {})
    assert "unit_check = false" in str(ei.value)
    info = {}
    log = load_imu(_imu_source(tmp_path, csv, "rad/s", "g", extra="unit_check = false"), None, None, info)
    assert len(log) == 3000 and info["imu_units_check"] == {"skipped": "[imu] unit_check = false"}


def test_unit_check_passes_the_real_logs():
    """The check must not refuse the real recordings: PSINS vehicle (increments, 200 Hz)
    and drive-0708 (deg/s and g) in their declared units."""
    _need(PSINS)
    from deepnav.io.psins import read_psins_tc_mat
    from deepnav.process.imu_check import W_QUIET_MAX, check_imu_units

    class _Src:
        format, path, layout = "psins_mat", str(PSINS), None
    out = check_imu_units(read_psins_tc_mat(PSINS).imu, _Src)
    assert out["median_f_m_s2"] == pytest.approx(9.8, abs=0.3)
    assert out["quiet_rate_rad_s"] < 0.01 * W_QUIET_MAX     # static MEMS: ~1e-4 rad/s


# ------------------------------------------------------------------ lost IMU samples
def test_lost_samples_counts_drops_holes_and_ignores_jitter():
    """Closed-form truth: a 200 Hz grid with known drops, a 3-s hole, a late stamp pair
    (8 ms then 2 ms, complete increments) and, separately, +-0.4 T uniform jitter."""
    from deepnav.io.imu_readers import lost_samples
    T = 0.005
    grid = np.arange(4000) * T + 100.0
    drop = np.zeros(4000, bool)
    drop[[50, 51, 52, 700, 1500]] = True           # 3 consecutive, then singles
    drop[2000:2600] = True                         # 3-s hole
    t = grid[~drop].copy()
    late = 3000 - drop[:3000].sum()                # index of grid sample 3000 in t
    t[late] += 0.003                               # 8 ms then 2 ms
    dt = np.diff(t)
    k = np.flatnonzero(np.concatenate([[False], dt > 1.5 * T]))
    n = lost_samples(t, T, k)
    assert dict(zip(t[k].round(3), n)) == {round(grid[53], 3): 3, round(grid[701], 3): 1,
                                           round(grid[1501], 3): 1, round(grid[2600], 3): 600,
                                           round(grid[3000] + 0.003, 3): 0}
    rng = np.random.default_rng(3)
    tj = grid + rng.uniform(-0.4 * T, 0.4 * T, grid.size)
    kj = np.flatnonzero(np.concatenate([[False], np.diff(tj) > 1.5 * T]))
    assert kj.size > 100 and not lost_samples(tj, T, kj).any()


def _psins_copy(tmp_path, name, fn):
    import scipy.io as sio
    m = sio.loadmat(PSINS)
    imu = fn(m["imu"])
    p = tmp_path / name
    sio.savemat(p, {"imu": imu, "obss": m["obss"], "ephs": m["ephs"], "t0": m["t0"]})
    return p


def _psins_config(tmp_path, mat):
    toml = tmp_path / "ps.toml"
    toml.write_text(f"""
[run]
plots = false
[imu]
format = "psins_mat"
path = "{mat}"
[gnss]
format = "psins_mat"
path = "{PSINS}"
""")
    return toml


def test_psins_3s_imu_hole_while_moving_stays_with_spp(tmp_path):
    """Trial ps_gap3: 3 s of the PSINS vehicle's increments removed while it drives
    (95-98 s). Before: the lost increments were a 3-s free fall (44 m of gravity), one
    divergence, filter - SPP 36.3 m rms against the bound 10.1 m (VIOLATED). Now the
    gap-ending sample's rate is held over the hole: the check holds, no divergence. With the
    grade inferred from the data (industrial: its low noise), the held rate once made the
    filter reject the fixes after the hole (a declared divergence 8 s later): the motion
    inside a hole is unknown, so the pass now re-starts at the first fix after it (an
    ``imu_gap`` re-start, not a divergence), the instrument estimates of the last epoch
    before the hole kept."""
    _need(PSINS)
    from deepnav.process import load_process_config, process
    mat = _psins_copy(tmp_path, "gap.mat", lambda imu: imu[~((imu[:, 6] > 95.0) & (imu[:, 6] < 98.0))])
    res = process(load_process_config(_psins_config(tmp_path, mat)))
    assert "3 gap" in res.stats["init"]["imu_quality"]     # the hole + the 2 late stamps, said
    inv = res.stats["spp_invariant"]
    assert inv["ok"], inv
    assert inv["filter_minus_spp_rms_m"] < 2.0       # all-sample run: 0.59 m
    ig = res.stats["init"]["integrity"]
    assert ig["n_divergence"] == 0
    holes = [e for e in ig["events"] if e["kind"] == "hole"]
    assert len(holes) == 1 and abs(holes[0]["firing_since"] - 95.0) < 0.1 and ig["n_reinit"] == 1


def test_psins_10pct_rows_dropped_keeps_every_epoch(tmp_path):
    """Trial ps_drop10: 10 % of the rows dropped at random. Before: 16 of 135 GNSS epochs
    discarded (their own sample lost, the neighbours exactly T away, rounding > T), 2
    divergences, filter - SPP 1.85 m. Now every epoch is used, no divergence."""
    _need(PSINS)
    from deepnav.process import load_process_config, process
    rng = np.random.default_rng(7)

    def drop(imu):
        return imu[np.sort(rng.choice(len(imu), int(0.9 * len(imu)), replace=False))]
    mat = _psins_copy(tmp_path, "drop.mat", drop)
    res = process(load_process_config(_psins_config(tmp_path, mat)))
    assert res.stats["spp_invariant"]["n"] == 135
    assert res.stats["init"]["integrity"]["n_divergence"] == 0
    assert res.stats["spp_invariant"]["filter_minus_spp_rms_m"] < 1.0   # all-sample run: 0.59 m


def test_align_epochs_keeps_an_epoch_whose_own_sample_was_lost():
    from deepnav.process.loading import align_epochs
    T = 0.005
    t = 185492.5 + np.arange(1, 400) * T
    t = np.delete(t, 199)                          # the sample at 185493.5 lost
    i, dt, ok = align_epochs(t, np.array([185493.5]), T)
    assert ok.all() and abs(abs(dt[0]) - T) < 1e-9


def _drive_toml(tmp_path, extra_gnss="", extra_layout="", extra_filter="", time_offset="-0.125 s",
                smoother=True):
    toml = tmp_path / "d.toml"
    toml.write_text(f"""
[run]
plots = false
[imu]
format = "csv"
path = "{DRIVE / 'imu_1934.csv'}"
time_offset = "{time_offset}"
mount_rpy = [180, -6.79, 185.35]
mount_inverse = true
[imu.layout]
kind = "rate"
gyro_unit = "deg/s"
accel_unit = "g"
header_rows = 0
ax = 0
ay = 1
az = 2
gx = 3
gy = 4
gz = 5
time = 6
time_unit = "ms"
time_scale = "tag"
{extra_layout}
[gnss]
format = "pos"
path = "{DRIVE / 'gnss_1934_sf.pos'}"
{extra_gnss}
[filter]
coupling = "loose"
smoother = {str(smoother).lower()}
lever_arm = [0, -0.05, 0]
{extra_filter}
""")
    return toml


# ------------------------------------------------------------------ noise adaptation
@pytest.mark.slow
def test_noise_adaptation_says_when_it_failed(tmp_path):
    """Trial dg_flip2: drive-0708 with the IMU x and y axes both reversed (a rotation,
    so not refused): the summary used to say the noise had been inflated (x256) 'to make
    the filter consistent'. Now the adaptation stops at its bounds (white noise x4, bias
    instability x the grade's factor, measurement sigmas x5) and says STILL INCONSISTENT
    (exit 3), naming the likely causes."""
    _need(DRIVE / "imu_1934.csv")
    from deepnav.process import load_process_config, process, summary_text
    toml = _drive_toml(tmp_path, extra_layout='axes = ["-x", "-y", "z"]', extra_gnss="use_vel = false",
                       extra_filter="nhc = true\ngate = 400", time_offset="-0.26 s", smoother=False)
    res = process(load_process_config(toml))
    na = res.stats["init"]["noise_adaptation"]
    assert na["white_factor"] <= 4.0 and na["consistent"] is False
    txt = summary_text(res)
    assert "STILL INCONSISTENT" in txt and "to make the filter consistent" not in txt
    assert any(ln.startswith("WARNING: the filter is STILL INCONSISTENT") and "axes" in ln for ln in txt.splitlines())


# ------------------------------------------------------------------ heading vs motion
@pytest.mark.slow
def test_drive_lagging_pos_velocity_heading_is_flagged(tmp_path):
    """Trial drive_base: drive-0708 loose on its .pos with use_vel = true: the .pos
    velocities lag their positions by ~0.13 s and pull the heading (median sideslip of the
    smoothed velocity in body axes -13.1 deg, said by nothing). Now, with ``vel_lag`` not
    written, the measured lag is compensated and said on the summary line (sideslip about
    1 deg); written as 0 by the user it is kept (the summary still reports the measured
    lag, uncompensated, with its hint)."""
    _need(DRIVE / "imu_1934.csv")
    from deepnav.process import load_process_config, process, summary_text
    res = process(load_process_config(_drive_toml(tmp_path)))
    d = res.stats["init"]["time_offset"]
    assert abs(d["vel_lag_applied_s"] - 0.13) < 0.05 and abs(res.config.gnss.vel_lag - d["vel_lag_applied_s"]) < 1e-12
    assert abs(res.stats["mounting_check"]["sideslip_median_deg"]) < 3.0
    assert "compensated: [gnss] vel_lag not set" in summary_text(res)
    res0 = process(load_process_config(_drive_toml(tmp_path, extra_gnss="vel_lag = 0.0")))
    assert res0.config.gnss.vel_lag == 0.0 and "vel_lag_applied_s" not in res0.stats["init"]["time_offset"]
    txt0 = summary_text(res0)
    assert "lag their positions by +0.1" in txt0 and "[gnss] vel_lag compensates it" in txt0


def test_declared_rate_that_is_not_the_logs_is_noted(tmp_path):
    """Trial dg_dec50_rate100: a 50 Hz log declared rate_hz = 100 Hz was only reported as
    27429 'gaps'. Now load_imu notes the mismatch (a summary 'warning:' line, not a stderr
    line, so a run that then fails still prints one error line)."""
    from deepnav.process import load_process_config
    from deepnav.process.loading import load_imu
    csv = _static_csv(tmp_path, rate=50.0, n=1500)
    src = _imu_source(tmp_path, csv, "deg/s", "g")
    info = {}
    load_imu(src, None, None, info)
    assert "note_rate_hz" not in info                     # rate from the stamps: nothing to say
    toml = tmp_path / "p.toml"
    toml.write_text(toml.read_text().replace('time_scale = "gps_sow"', 'time_scale = "gps_sow"\nrate_hz = "100 Hz"'))
    info = {}
    load_imu(load_process_config(toml).imu, None, None, info)
    assert "rate_hz = 100 Hz" in info["note_rate_hz"] and "(50 Hz)" in info["note_rate_hz"]
