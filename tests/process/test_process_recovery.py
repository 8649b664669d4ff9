"""Integrity and recovery inside ``deepnav process`` on real GNSS data: the station-0759
RINEX 2.10 pseudoranges (30-s epochs, no Doppler) with a synthetic ideal static IMU CSV
(as tests/process/test_process_rinex.py) into which an unmodelled accelerometer fault
(a vertical doublet, +1.5 then -1.5 m/s^2 for 30 s each: the static
alignment runs over the whole station span, fault included, and a vertical zero-mean
fault leaves its levelling and accelerometer-bias estimate alone; the INS comes out of
it 1.35 km low with no velocity error) is written while GNSS is withheld by an outage
window. The plain filter comes back kilometres off and gates out every pseudorange; with
``[filter] recover = true`` the monitor declares the divergence, the run re-starts from
the next single-point fix with the instrument estimates kept, and ends at the SPP level
(SPP and filter both judged against the station's surveyed coordinates)."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from deepnav.constants import OMEGA_E
from deepnav.earth import ecef_to_geodetic, normal_gravity
from deepnav.estimation.integrity import Quality
from deepnav.process import load_process_config, process, summary_text, write_outputs

from .conftest import DATA, station_toml

STATION = (DATA / "station-0759-2005-04-02").resolve()
R_HDR = np.array([-3976219.5082, 3382372.5671, 3652512.9849])
SOW0 = 6 * 86400.0            # 2005-04-02 00:00:00 GPST
FAULT = (100.0, 160.0)        # s after SOW0: +1.5 then -1.5 m/s^2 (30 s each) on the down accelerometer
WINDOW = (85.0, 175.0)        # GNSS withheld (epochs 90, 120, 150 s)


def _write_case(d, recover: bool):
    obs, nav = STATION / "07590920.05o", STATION / "07590920.05n"
    lat, lon, h = ecef_to_geodetic(R_HDR)
    rate = 50.0
    t = SOW0 - 1.0 + np.arange(1, int(301 * rate) + 1) / rate
    g = normal_gravity(lat, h)
    w = OMEGA_E * np.array([np.cos(lat), 0.0, -np.sin(lat)])          # FRD = NED (north, level)
    tt = t - SOW0
    mid = 0.5 * (FAULT[0] + FAULT[1])
    az = -g + np.where((tt > FAULT[0]) & (tt <= mid), 1.5, 0.0) - np.where((tt > mid) & (tt <= FAULT[1]), 1.5, 0.0)
    if not (d / "imu.csv").exists():
        rows = "".join(f"{ti:.3f},{w[0]:.9e},{w[1]:.9e},{w[2]:.9e},0,0,{a:.6f}\n" for ti, a in zip(t, az))
        (d / "imu.csv").write_text("t,gx,gy,gz,ax,ay,az\n" + rows)
    p = d / f"p_{int(recover)}.toml"
    p.write_text(station_toml(
        obs, nav, run='name = "station-fault"',
        filter_=(f"recover = {str(recover).lower()}\n"
                 "adapt_noise = false          # the fault is transient: recovery, not the noise matching, is under test"),
        extra=f"[outage]\nwindows = [[{SOW0 + WINDOW[0]}, {SOW0 + WINDOW[1]}]]\n"))
    return load_process_config(p)


@pytest.fixture(scope="module")
def cases(tmp_path_factory):
    if not (STATION / "07590920.05o").is_file() or not (STATION / "07590920.05n").is_file():
        pytest.skip(f"real data absent: {STATION}")
    d = tmp_path_factory.mktemp("recovery")
    return {r: process(_write_case(d, r)) for r in (False, True)}, d


def _spp_rms(res):
    sp = res.spp
    ok = sp.valid & np.all(np.isfinite(sp.r_e), 1)
    return float(np.sqrt(np.mean(np.sum((sp.r_e[ok] - R_HDR) ** 2, 1))))


def test_plain_filter_truly_diverges(cases):
    res = cases[0][False]
    rec = res.forward
    after = rec.meas_idx * res.T > WINDOW[1]
    assert np.linalg.norm(rec.ep_r[-1] - R_HDR) > 100.0            # hundreds of metres off at the end
    have = np.isfinite(rec.innov[after][..., 0])
    assert rec.accepted[after][..., 0].sum() < 0.7 * have.sum()    # most pseudoranges gated out
    ig = res.stats["init"]["integrity"]
    assert ig["n_divergence"] >= 1 and ig["n_reinit"] == 0          # detected, not acted on
    assert not ig["recover"]
    assert not res.stats["spp_invariant"]["ok"]
    assert "WARNING: never-worse-than-SPP VIOLATED" in summary_text(res)


def test_recovery_reinitialises_and_returns_to_spp_level(cases):
    res = cases[0][True]
    ig = res.stats["init"]["integrity"]
    kinds = [e["kind"] for e in ig["events"]]
    assert kinds == ["divergence", "reinit"], ig["events"]
    div, rei = ig["events"]
    assert div["reason"] == "reject_rate" and div["t"] > WINDOW[1]
    assert rei["t"] == div["t"] and ig["reinit_t_s"] == [rei["t"]]   # from the divergent epoch's own fix
    rec = res.forward
    assert rec.meas_idx.size == cases[0][False].forward.meas_idx.size   # every epoch once
    after = rec.meas_idx * res.T > rei["t"]
    assert after.sum() >= 2
    # back to the single-point level: error against the survey vs SPP's own rms
    e_after = np.linalg.norm(rec.ep_r[after] - R_HDR, axis=1)
    assert np.all(e_after < 2.0 * _spp_rms(res)), (e_after, _spp_rms(res))
    have = np.isfinite(rec.innov[after][..., 0])
    assert rec.accepted[after][..., 0].sum() == have.sum()             # every pseudorange accepted again
    inv = res.stats["spp_invariant"]
    assert not inv["ok"]                           # the diverged 90 s are in the whole-run figure ...
    assert inv["after_last_reinit"]["ok"]          # ... after the re-start the filter is within it
    txt = summary_text(res)
    assert f"re-initialised at t={rei['t']:.3f} s" in txt and "reason reject_rate" in txt
    assert "after the last re-initialisation" in txt


def test_instrument_estimates_and_covariance_kept(cases):
    res = cases[0][True]
    rec = res.forward
    L = rec.layout
    ev = res.stats["init"]["integrity"]["events"][0]
    kf = res.stats["init"]["integrity"]["reinit_k"][0]
    g = int(np.flatnonzero(rec.meas_idx == ev["good_epoch_k"])[0])   # last good epoch
    assert ev["good_epoch_t"] < WINDOW[0]          # before the outage: the last consistent update
    e = int(np.flatnonzero(rec.meas_idx == kf)[0])       # last epoch of the diverged segment
    j = int(np.flatnonzero(rec.out_idx == kf)[0])        # first row of the re-started one
    inst = np.r_[np.arange(L.n)[L.slices["gyro_drift"]], np.arange(L.n)[L.slices["accel_bias"]]]
    np.testing.assert_array_equal(rec.params[j], rec.ep_params[g])              # calibration carried over
    np.testing.assert_allclose(rec.sigma[j, inst], rec.ep_sigma[g, inst], rtol=1e-12)
    # what was not kept: the diverged filter had pulled the vertical accelerometer bias
    assert abs(rec.ep_params[e, 2] - rec.ep_params[g, 2]) > 1e-2 * 9.80665e-3 * 10   # > 0.1 mg off
    assert np.all(rec.sigma[j, L.pos] == pytest.approx(10.0))                   # navigation reset
    assert np.linalg.norm(rec.r[j] - R_HDR) < 30.0                              # from the fix
    assert np.linalg.norm(rec.r[j - 1] - R_HDR) > 100.0                         # the diverged state


def test_quality_column_and_smoother_segments(cases):
    res, d = cases[0][True], cases[1]
    import pyarrow.parquet as pq
    out = d / "out"
    write_outputs(res, out)
    q = pq.read_table(out / "solution.parquet").column("quality").to_numpy()
    rec = res.forward
    assert q.size == rec.out_idx.size
    kf = res.stats["init"]["integrity"]["reinit_k"][0]
    assert np.flatnonzero(q & int(Quality.REINIT)).tolist() == [int(np.flatnonzero(rec.out_idx == kf)[0])]
    t = rec.t                                  # processing time = GPS time - (SOW0 - 1 s)
    # last accepted epoch before the window at 61 s; GNSS bit for 1.5 intervals (45 s) after
    # an accepted epoch; the next accepted one at 181 s
    coast = (t > 61.0 + 45.0 + 0.05) & (t < 181.0 - 0.05)
    assert coast.sum() > 500
    assert np.all((q[coast] & int(Quality.COASTING)) != 0) and not np.any(q[coast] & int(Quality.GNSS))
    assert np.all((q[~coast & (t >= 1.0)] & int(Quality.GNSS)) != 0)   # (before the first epoch: coasting)
    qs = pq.read_table(out / "smoothed.parquet").column("quality").to_numpy()
    assert qs.size == res.smoothed.idx.size
    sm = res.smoothed
    # the smoother never runs across the re-start: the diverged segment's last epoch keeps
    # its forward state (d = 0 at a segment end), nothing from after the re-start pulls it back
    e = int(np.flatnonzero(rec.meas_idx == kf)[0])
    assert np.allclose(sm.d[e], 0.0)
    assert np.linalg.norm(sm.r[-1] - R_HDR) < 2.0 * _spp_rms(res)


def test_recover_off_is_the_plain_pass(cases):
    a, b = cases[0][False], cases[0][True]
    e = np.flatnonzero(a.forward.meas_idx * a.T < 170.0)      # before any divergence both runs agree
    np.testing.assert_array_equal(a.forward.ep_r[e], b.forward.ep_r[e])


def test_psins_vehicle_no_event_and_unchanged(psins_mat):
    """The real PSINS vehicle run: no divergence, no re-start, never worse than SPP, and the
    recovering pass is bit-for-bit the plain one (recover = false)."""
    from deepnav.process import load_gnss, load_imu

    from .conftest import EXAMPLE
    cfg = load_process_config(EXAMPLE)
    cfg = dataclasses.replace(cfg, plots=False, imu=dataclasses.replace(cfg.imu, path=str(psins_mat)),
                              gnss=dataclasses.replace(cfg.gnss, path=str(psins_mat)))
    log, g = load_imu(cfg.imu), load_gnss(cfg.gnss)
    on = process(cfg, log, g)
    off = process(dataclasses.replace(cfg, filter=dataclasses.replace(cfg.filter, recover=False)), log, g)
    ig = on.stats["init"]["integrity"]
    assert ig["recover"] and ig["events"] == [] and ig["n_reinit"] == 0
    assert off.stats["init"]["integrity"]["n_divergence"] == 0
    assert not np.any(on.quality & int(Quality.REINIT))
    inv = on.stats["spp_invariant"]
    assert inv["mode"] == "scatter" and inv["ok"] and inv["filter_minus_spp_rms_m"] < 0.5 * inv["bound"]
    for f in ("r", "v", "C_nb", "params", "sigma"):
        np.testing.assert_array_equal(getattr(on.forward, f), getattr(off.forward, f))
    np.testing.assert_array_equal(on.smoothed.r, off.smoothed.r)
    np.testing.assert_array_equal(on.quality, off.quality)


def test_drive_0708_moving_fault_recovered():
    """A moving real recording: drive-0708 (loose coupling on the receiver's .pos fixes, NHC,
    the author's 11 outage windows) with an unmodelled +2 m/s^2 step on the IMU x
    accelerometer for 6 s inside the third outage window (15 s). The plain filter comes
    back ~100 m off and keeps gating fixes for minutes (many declared divergences); with
    recovery one re-start, and after it the filter is within the fixes' scatter again."""
    from deepnav.process.loading import load_imu, load_pos_fixes
    ex = Path(__file__).resolve().parents[2] / "examples" / "process_drive_0708.toml"
    if not (DATA / "drive-0708" / "imu_1934.csv").is_file():
        pytest.skip("real data absent: drive-0708")
    cfg = dataclasses.replace(load_process_config(ex), plots=False)
    g = load_pos_fixes(cfg.gnss)
    log = load_imu(cfg.imu, g.week0, None, {})
    a, b = cfg.outage.all_windows()[2]
    m = (log.t > a + 2.0) & (log.t <= a + 8.0)
    dv = log.dv_b.copy()
    dv[m, 0] += 2.0 * log.intervals[m]
    flog = dataclasses.replace(log, dv_b=dv)
    res = {r: process(dataclasses.replace(cfg, filter=dataclasses.replace(cfg.filter, recover=r, adapt_noise=False)),
                      flog, g)
           for r in (False, True)}
    plain, rec = res[False].stats, res[True].stats
    assert plain["init"]["integrity"]["n_divergence"] >= 3
    assert not plain["spp_invariant"]["ok"] and plain["spp_invariant"]["filter_minus_spp_rms_m"] > 10.0
    ig = rec["init"]["integrity"]
    assert [e["kind"] for e in ig["events"]] == ["divergence", "reinit"], ig["events"]
    div = ig["events"][0]
    assert res[True].sow0 + div["t"] > b                      # declared after the window, from its data
    assert div["good_epoch_t"] is not None and res[True].sow0 + div["good_epoch_t"] < a
    after = rec["spp_invariant"]["after_last_reinit"]
    assert after["ok"] and after["n"] > 1000
    fr = res[True].forward
    kf = ig["reinit_k"][0]
    j = int(np.flatnonzero(fr.out_idx == kf)[0])
    gi = int(np.flatnonzero(fr.meas_idx == div["good_epoch_k"])[0])
    np.testing.assert_array_equal(fr.params[j], fr.ep_params[gi])       # calibration of the good epoch
    # the rest of the outage evaluation: the recovered run is far better than the plain one
    assert rec["outage"]["forward_mean_h_m"] < 0.5 * plain["outage"]["forward_mean_h_m"]
