"""Real data: PSINS vehicle (MEMS IMU + raw GPS L1), tight coupling in ECEF.

No reference trajectory exists for this file, so the checks are consistency checks
against the single-point solution and the filter's own statistics. Thresholds are in
physical units and chosen well away from the measured values (docs/processing.md).
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pyarrow.parquet as pq
import pytest

from deepnav.cli.process import process_command
from deepnav.constants import DEG_PER_H
from deepnav.process import load_gnss, load_imu, load_process_config, process

from .conftest import EXAMPLE


def _variant(cfg, **kw):
    for sec, d in kw.items():
        cfg = dataclasses.replace(cfg, **{sec: dataclasses.replace(getattr(cfg, sec), **d)})
    return cfg


@pytest.fixture(scope="module")
def base(psins_mat):
    cfg = load_process_config(EXAMPLE)
    cfg = dataclasses.replace(cfg, plots=False,
                              imu=dataclasses.replace(cfg.imu, path=str(psins_mat)),
                              gnss=dataclasses.replace(cfg.gnss, path=str(psins_mat)))
    log, g = load_imu(cfg.imu), load_gnss(cfg.gnss)
    return cfg, log, g


@pytest.fixture(scope="module")
def run_all(base):
    cfg, log, g = base
    return process(cfg, log, g)


def test_static_start_and_time_alignment(run_all):
    info = run_all.stats["init"]
    assert info["mode"] == "static"
    assert 60.0 < info["static_s"] < 75.0                # the vehicle starts moving near 70 s
    assert info["max_abs_time_offset_s"] <= 0.0025       # GNSS epochs on IMU samples (200 Hz)
    assert run_all.forward.meas_idx.size >= 130
    # heading from the back-propagated course agrees with the track once moving
    from deepnav.process.geometry import _course
    rec = run_all.forward
    crs, spd = _course(rec.ep_v, rec.ep_r)
    from deepnav.attitude import euler_from_dcm_nb
    from deepnav.earth import dcm_en_ned, ecef_to_geodetic
    lat, lon, _ = ecef_to_geodetic(rec.ep_r)
    yaw = euler_from_dcm_nb(np.swapaxes(dcm_en_ned(lat, lon), 1, 2) @ rec.ep_C)[2]
    m = spd > 3.0
    d = np.degrees(np.angle(np.exp(1j * (yaw[m] - crs[m]))))
    assert np.median(np.abs(d)) < 5.0


def test_every_epoch_updates_and_solution_is_continuous(run_all):
    rec = run_all.forward
    assert np.all(rec.nmeas >= 8)                        # >= 4 satellites, pr + rate
    c = run_all.stats["continuity"]
    assert c["max_pos_correction_m"] < 1.0               # no position jump at the resets
    assert c["max_vel_correction_m_s"] < 0.3
    assert c["max_normalized_pos_correction"] < 4.0
    # between 50 Hz outputs the velocity changes by what a car can do (< 1 g over 20 ms)
    assert c["max_vel_step_between_outputs_m_s"] < 9.81 * c["output_interval_s"]


def test_agrees_with_spp_within_expected_scatter(run_all):
    s = run_all.stats["spp_minus_filter_prior"]
    assert s["n"] >= 130
    assert s["frac_within_3sigma"] > 0.97
    assert s["rms_h_m"] < 1.0 and s["rms_u_m"] < 1.5
    assert max(abs(x) for x in s["mean_enu_m"]) < 0.5


def test_normalized_innovations(run_all):
    for k in ("pr", "prr"):
        d = run_all.stats[f"innov_{k}"]
        assert d["n"] > 800
        assert d["rejected"] < 0.01 * d["n"]
        assert abs(d["mean"]) < 0.15
        assert 0.3 < d["std"] < 1.5                       # measured ~0.53 / 0.59 with the example R


def test_accelerometer_biases_settle(run_all):
    inst = run_all.stats["instrument"]
    for nm in ("b_x", "b_y", "b_z"):
        e = inst[nm]
        assert e["sigma_final"] < 0.05 * e["sigma_initial"]     # 30 mg -> below 1.5 mg
        assert abs(e["change_last_30s"]) < 3 * e["sigma_final"]
        assert abs(e["final"]) < 10.0                          # mg


def test_gyro_biases_settle_from_the_readme_prior(base):
    """With the README's 6e-4 rad/s prior (no static-mean prior), the sigmas shrink."""
    cfg, log, g = base
    res = process(_variant(cfg, init=dict(static_bias_prior=False)), log, g)
    inst = res.stats["instrument"]
    for nm, shrink in (("d_x", 10.0), ("d_y", 10.0), ("d_z", 2.0)):
        e = inst[nm]
        assert e["sigma_initial"] == pytest.approx(6e-4 / DEG_PER_H, rel=1e-3)   # P at the first epoch
        assert e["sigma_final"] < e["sigma_initial"] / shrink, (nm, e)
        assert abs(e["change_last_30s"]) < 3 * e["sigma_final"], (nm, e)


def test_smoother_on_real_data(run_all):
    sm, rec = run_all.smoothed, run_all.forward
    assert sm is not None
    assert np.all(sm.sigma <= rec.ep_sigma * (1 + 1e-6) + 1e-12)
    d = np.linalg.norm(sm.r - rec.ep_r, axis=1)
    assert d.max() < 1.5                                    # smoothed and forward agree to m level


def test_three_satellites_keep_updating(base, run_all):
    cfg, log, g = base
    res3 = process(_variant(cfg, gnss=dict(reduce_to=3, reduce_from=75.0)), log, g)
    rec3, rec = res3.forward, run_all.forward
    t = rec3.meas_idx * res3.T + res3.sow0 - log.t[0] + res3.T
    after = t >= 75.0
    assert len(res3.stats["init"]["reduced_to"]) == 3
    assert np.all(rec3.nmeas[after] == 6)                    # 3 pseudoranges + 3 rates, all accepted
    assert np.all(rec3.nmeas[~after] >= 8)
    d = np.linalg.norm(rec3.ep_r - rec.ep_r, axis=1)
    assert d[after].max() < 5.0                              # measured ~1.9 m after 60 s
    assert d[after][-10:].mean() > 0.2                       # the geometry loss is visible
    # the filter knows it is worse: its sigma grows but stays bounded
    s3 = np.linalg.norm(rec3.ep_sigma[:, :3], axis=1)
    assert s3[after][-1] > 2 * np.linalg.norm(rec.ep_sigma[-1, :3])
    assert s3[after][-1] < 20.0
    # its errors (against the all-satellite solution) are inside its 3 sigma
    assert np.all(d[after] < 3 * s3[after] + 0.5)


def test_cli_writes_outputs(tmp_path, psins_mat, capsys):
    text = EXAMPLE.read_text().replace("../../shared/data/psins-vehicle/insgpseo_tc.mat", str(psins_mat))
    cfg = tmp_path / "p.toml"
    cfg.write_text(text)
    out = tmp_path / "out"
    assert process_command(cfg, out) == 0
    stdout = capsys.readouterr().out
    assert "innovations pr" in stdout and "SPP - filter" in stdout
    names = {p.name for p in out.iterdir()}
    for n in ("solution.parquet", "smoothed.parquet", "innovations.parquet", "spp_comparison.parquet",
              "summary.json", "track.png", "innovations.png", "instrument.png", "spp_difference.png",
              "attitude.png"):
        assert n in names, n
    sol = pq.read_table(out / "solution.parquet")
    assert {"gps_sow", "lat_rad", "d_z", "b_x", "sigma_d_z"} <= set(sol.column_names)
    inn = pq.read_table(out / "innovations.parquet")
    assert set(np.unique(np.asarray(inn["kind"]))) == {"pr", "prr"}


def test_reference_comparison(base, run_all, tmp_path):
    """A reference file (RTKLIB .pos, ECEF, week + sow) built from the smoothed solution
    plus a known 2 m offset in ECEF x is compared at the filter output times."""
    cfg, log, g = base
    sm = run_all.smoothed
    sow = run_all.sow0 + sm.t
    lines = ["% made by deepnav's tests from the smoothed solution",
             "%  GPST                  x-ecef(m)      y-ecef(m)      z-ecef(m)   Q  ns"]
    for t, r in zip(sow, sm.r + np.array([2.0, 0.0, 0.0])):
        lines.append(f"{run_all.week0} {t:.3f} {r[0]:.4f} {r[1]:.4f} {r[2]:.4f} 5 8")
    p = tmp_path / "ref.pos"
    p.write_text("\n".join(lines) + "\n")
    res = process(dataclasses.replace(cfg, reference=str(p)), log, g)
    st = res.stats["reference"]
    assert st["n"] > 5000
    err = np.linalg.norm(st["rms_enu_m"])
    assert 1.5 < err < 2.8            # the 2 m offset, plus forward-minus-smoothed (~0.2 m rms)
