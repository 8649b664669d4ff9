"""Real u-blox receiver through ``deepnav process`` (tight coupling), with a synthetic hand-held
MEMS IMU consistent with the log's own NAV-PVT trajectory (the log has no IMU):
``examples/make_synthetic_walk_imu.py`` writes the CSV (~156 Hz, irregular 6-9 ms steps,
biases of a few mg and deg/h) and the test runs the example config
``examples/process_ubx_walk.toml`` on the REAL GNSS measurements of
``ubx-2025-08-28/gnss_1730.ubx``.

The reference is NAV-PVT (the receiver's RTK fix). Every broadcast-only solution sits at a
common constant offset from it (about E +6.6, N +4.3, U -4.7 m, docs/spp.md: the RTK base
datum, presumably); it is estimated ONCE, as the SPP's mean difference from NAV-PVT, and
removed from both the SPP and the filter before their errors are compared (the filter,
which uses the same broadcast measurements, shares it).
"""
from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from deepnav.constants import DEG
from deepnav.estimation.integrity import rms3d, spp_invariant
from deepnav.process import load_process_config, process
from deepnav.process.geometry import _enu_of

from .conftest import DATA

ROOT = Path(__file__).resolve().parents[2]
UBX = (DATA / "ubx-2025-08-28" / "gnss_1730.ubx").resolve()
EXAMPLE = ROOT / "examples" / "process_ubx_walk.toml"


def _generator():
    spec = importlib.util.spec_from_file_location("make_synthetic_walk_imu", ROOT / "examples"
                                                  / "make_synthetic_walk_imu.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    if not UBX.is_file():
        pytest.skip(f"real data not found: {UBX} (../shared/data absent)")
    from deepnav.gnss.ubx import read_ubx
    pvt = read_ubx(UBX).pvt
    d = tmp_path_factory.mktemp("ubx_walk")
    gen = _generator()
    truth = gen.make_walk_imu(UBX, d / "out" / "walk_imu.csv", seed=1, pvt=pvt)
    return d, pvt, truth, gen


def _run(walk, systems):
    d, pvt, truth, gen = walk
    txt = EXAMPLE.read_text()
    assert 'path = "../../shared/data/ubx-2025-08-28/gnss_1730.ubx"' in txt
    txt = txt.replace('path = "../../shared/data/ubx-2025-08-28/gnss_1730.ubx"', f'path = "{UBX}"')
    txt = txt.replace('systems = "GEC"', f'systems = "{systems}"').replace("plots = true", "plots = false")
    p = d / f"p_{systems}.toml"
    p.write_text(txt)
    return process(load_process_config(p))


def _errors(res, pvt):
    """ENU differences from NAV-PVT (at the IMU sample time of each epoch) of the SPP and of
    the forward filter (antenna), the common offset (SPP mean) and the invariant."""
    rec, spp = res.forward, res.spp
    rows = np.asarray(res.ep_rows)
    t = spp.sow[rows]
    ref = np.stack([np.interp(t, pvt["sow"], pvt["r_e"][:, i]) for i in range(3)], 1)
    C = _enu_of(ref)
    lever = np.asarray(res.config.filter.lever_arm, float)
    r_f = rec.ep_r + np.einsum("kij,j->ki", rec.ep_C, lever)
    r_s = spp.r_e[rows]
    ok = np.all(np.isfinite(r_s), 1)
    d_s = np.einsum("kji,kj->ki", C, r_s - ref)[ok]
    d_f = np.einsum("kji,kj->ki", C, r_f - ref)[ok]
    off = d_s.mean(0)
    ref_shift = ref[ok] + np.einsum("kij,j->ki", C[ok], off)
    inv = spp_invariant(r_f[ok], r_s[ok], r_ref=ref_shift)
    return d_s - off, d_f - off, off, inv


def _check_common(res, pvt, walk, max_rms, iono_model=True):
    st = res.stats
    d_s, d_f, off, inv = _errors(res, pvt)
    e_s, e_f = rms3d(d_s), rms3d(d_f)
    # the datum offset docs/spp.md reports for every broadcast solution of this log
    # (without an ionosphere model the uncorrected delay lifts the SPP's height by ~11 m)
    assert np.all(np.abs(off - np.array([6.6, 4.3, -4.7]))[: 3 if iono_model else 2] < [0.6, 1.0, 0.6][
        : 3 if iono_model else 2]), off
    # never worse than SPP (the integrity module's reference form), no divergence
    assert inv["mode"] == "reference" and inv["ok"], inv
    assert e_f <= e_s and e_f < max_rms, (e_f, e_s)
    assert np.max(np.hypot(d_f[:, 0], d_f[:, 1])) < 3.0
    assert st["init"]["integrity"]["n_divergence"] == 0
    ipr, iprr = st["innov_pr"], st["innov_prr"]
    assert ipr["rejected"] <= 0.01 * ipr["n"] and iprr["rejected"] <= 0.01 * iprr["n"]
    assert st["epochs_with_update"] >= 530
    # normalized innovations: below 1 for the pseudoranges (their errors -- multipath, the
    # ionosphere model's residual -- are slowly varying, a white R sized for them over-covers
    # the epoch-to-epoch change; docs/processing.md), not far above 1 anywhere
    # (no ionosphere model: the carried sigma, ~6 m at these elevations, covers a delay that
    # changes by millimetres between epochs: the std falls to ~0.09)
    assert (0.15 if iono_model else 0.05) < ipr["std"] < 1.2 and abs(ipr["mean"]) < 0.2
    assert 0.3 < iprr["std"] < 1.3 and abs(iprr["mean"]) < 0.3
    # the synthetic IMU's own truth: accelerometer biases recovered within 3 sigma, heading
    d, _, truth, gen = walk
    inst = st["instrument"]
    for ax, b in zip("xyz", gen.ACCEL_BIAS_MG):
        e = inst[f"b_{ax}"]
        assert abs(e["final"] - b) < 3 * e["sigma_final"] + 0.1, (ax, e, b)
    for ax, b in zip("xyz", gen.GYRO_BIAS_DEG_H):
        e = inst[f"d_{ax}"]
        assert abs(e["final"] - b) < 3 * e["sigma_final"] + 1.0, (ax, e, b)
    rec = res.forward
    t_ep = res.spp.sow[np.asarray(res.ep_rows)]          # the epochs' IMU sample times (GPS s)
    j = np.clip(np.searchsorted(truth["t"], t_ep - 1e-6), 0, truth["t"].size - 1)
    assert np.max(np.abs(truth["t"][j] - t_ep)) < 1e-6
    from deepnav.attitude import euler_from_dcm_nb
    from deepnav.earth import dcm_en_ned, ecef_to_geodetic
    lat, lon, _ = ecef_to_geodetic(rec.ep_r)
    Cne = np.swapaxes(dcm_en_ned(lat, lon), -1, -2)
    yaw_f = euler_from_dcm_nb(Cne @ rec.ep_C)[2]
    yaw_t = euler_from_dcm_nb(Cne @ truth["C_eb"][j])[2]
    dyaw = np.angle(np.exp(1j * (yaw_f - yaw_t)))
    late = t_ep - t_ep[0] > 30.0
    return e_s, e_f, float(np.sqrt(np.mean(dyaw[late] ** 2)) / DEG)


def test_ubx_multi_gnss_tight_never_worse_than_spp(walk):
    res = _run(walk, "GEC")
    gi = res.stats["init"]["gnss_input"]
    assert gi["format"] == "u-blox UBX" and gi["systems_observed"] == "GEC"
    assert all(gi["signals"][s]["single"] > 2000 for s in "GEC")          # >= 4 satellites x 535 epochs
    assert set(gi["observed_without_ephemeris"]) >= {"G02", "G08", "G15", "G18", "G24"}
    # no GPS Klobuchar in a 134-s log (subframe 4 page 18 every 12.5 min): the BeiDou model
    # for every system, and the summary says so
    assert all("BeiDou Klobuchar" in gi["iono"][s] for s in "GEC")
    L = res.forward.layout
    assert "isb_E" in L and "isb_C" in L
    # the filter's inter-system biases agree with the SPP's per-system clocks
    cs = res.spp.clk_sys_m
    for k, s in ((1, "E"), (2, "C")):
        dsp = np.nanmedian(cs[s] - cs["G"])
        assert abs(res.forward.ep_isb[-1, k] - dsp) < 1.5, (s, res.forward.ep_isb[-1], dsp)
    e_s, e_f, yaw_rms = _check_common(res, walk[1], walk, max_rms=2.0)
    assert yaw_rms < 5.0, yaw_rms
    print(f"GEC: SPP {e_s:.2f} m, filter {e_f:.2f} m (3-D rms about the common offset), heading rms {yaw_rms:.2f} deg")


def test_ubx_gps_only_four_satellites(walk):
    """The RTKLIB-conversion situation: GPS only, the 4 satellites with ephemerides."""
    res = _run(walk, "G")
    used = {s for j, s in enumerate(res.sats) if res.forward.accepted[:, j, 0].any()}
    assert used == {"G10", "G23", "G27", "G32"}
    assert not any(b.startswith("isb") for b in res.forward.layout.blocks)
    e_s, e_f, yaw_rms = _check_common(res, walk[1], walk, max_rms=2.5)
    assert yaw_rms < 8.0, yaw_rms
    print(f"G: SPP {e_s:.2f} m, filter {e_f:.2f} m, heading rms {yaw_rms:.2f} deg")


def test_not_a_ubx_log_one_error_line(tmp_path, capsys):
    from deepnav.cli.process import process_command
    bad = tmp_path / "bad.ubx"
    bad.write_bytes(b"this is not a u-blox log\n" * 40)
    imu = tmp_path / "imu.csv"
    imu.write_text("t,gx,gy,gz,ax,ay,az\n" + "".join(f"{408700 + 0.01 * i:.2f},0,0,0,0,0,-1\n"
                                                       for i in range(50)))
    cfg = tmp_path / "p.toml"
    cfg.write_text("""
[run]
plots = false
[imu]
format = "csv"
path = "imu.csv"
[imu.layout]
kind = "rate"
gyro_unit = "deg/s"
accel_unit = "g"
time = "t"
time_scale = "gps_sow"
[gnss]
format = "ubx"
path = "bad.ubx"
""")
    out = tmp_path / "out"
    code = process_command(cfg, out)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("error: ") and "bad.ubx" in err[0], err
    assert "not a UBX log" in err[0]
    assert not out.exists()


def test_ubx_config_keys(tmp_path):
    from deepnav.io.errors import InputError
    p = tmp_path / "p.toml"
    base = '[imu]\nformat = "csv"\npath = "i.csv"\n[imu.layout]\ntime = "t"\n[gnss]\nformat = "ubx"\n'
    p.write_text(base + 'path = "x.ubx"\nsystems = "GR"\n')
    with pytest.raises(InputError, match="gnss.systems"):
        load_process_config(p)
    p.write_text(base)
    with pytest.raises(InputError, match="gnss.path"):
        load_process_config(p)
    p.write_text(base + 'path = "x.ubx"\nfreq = "triple"\n')
    with pytest.raises(InputError, match="gnss.freq"):
        load_process_config(p)
    p.write_text(base + 'path = "x.ubx"\nsystems = "GC"\nfreq = "auto"\ncn0_sigma = "0.2 m"\n')
    g = load_process_config(p).gnss
    assert (g.systems, g.freq, g.cn0_sigma, g.use_rcv_std) == ("GC", "auto", 0.2, True)
    p.write_text(base + 'path = "x.ubx"\nfreq = "dual"\n')
    assert load_process_config(p).gnss.freq == "dual"
    p.write_text(base + 'path = "x.ubx"\n')
    assert load_process_config(p).gnss.freq == "auto"          # the default: the policy of `deepnav spp`


def _rtklib_rinex(ubx, d, ver):
    """RTKLIB's own conversion of the log (convrnx through pyrtklib): the held-back-data
    situation, 4 GPS and 8 BeiDou ephemerides, no Galileo one, no BeiDou observation."""
    p = pytest.importorskip("pyrtklib")
    import shutil
    src = d / "gnss_1730.ubx"
    shutil.copy(ubx, src)
    opt = p.rnxopt_t()
    for i in range(7):
        for j in range(64):
            opt.mask[(i, j)] = "1"
    opt.rnxver = ver
    opt.navsys = p.SYS_GPS | p.SYS_GAL | p.SYS_CMP | p.SYS_SBS
    opt.obstype = p.OBSTYPE_ALL
    opt.freqtype = p.FREQTYPE_ALL
    opt.ttol = 0.005
    obs, nav = d / f"rtk{ver}.obs", d / f"rtk{ver}.nav"
    assert p.convrnx(p.STRFMT_UBX, opt, str(src), [str(obs), str(nav)] + [""] * 7) == 1
    return obs, nav


@pytest.mark.parametrize("ver", [304, 211])
def test_rtklib_rinex_conversion_gps_only(walk, ver):
    """``format = 'rinex'`` on RTKLIB's conversion of the same log (RINEX 3.04 and 2.11):
    only the 4 GPS satellites have an ephemeris, the navigation file has no ionosphere
    coefficients (stated as NO MODEL, sigma inflated); never worse than SPP."""
    d = walk[0]
    obs, nav = _rtklib_rinex(UBX, d, ver)
    txt = EXAMPLE.read_text().replace("plots = true", "plots = false").replace(
        'format = "ubx"', 'format = "rinex"').replace(
        'path = "../../shared/data/ubx-2025-08-28/gnss_1730.ubx"', f'obs = "{obs}"\nnav = "{nav}"')
    p = d / f"p_rinex{ver}.toml"
    p.write_text(txt)
    res = process(load_process_config(p))
    gi = res.stats["init"]["gnss_input"]
    assert gi["format"].startswith("RINEX 3.04" if ver == 304 else "RINEX 2.11")
    assert gi["systems_observed"] == "G" and gi["ephemerides"]["E"] == 0
    assert gi["iono"]["G"].startswith("NO MODEL")
    used = {s for j, s in enumerate(res.sats) if res.forward.accepted[:, j, 0].any()}
    assert used == {"G10", "G23", "G27", "G32"}
    e_s, e_f, yaw_rms = _check_common(res, walk[1], walk, max_rms=2.5, iono_model=False)
    assert yaw_rms < 8.0
    print(f"RTKLIB RINEX {ver}: SPP {e_s:.2f} m, filter {e_f:.2f} m, heading rms {yaw_rms:.2f} deg")


def test_device_held_sideways(walk, tmp_path):
    """A hand-held device need not face the walking direction: turned 90 deg about its
    vertical, the example's unknown-heading search still gives a solution never worse than
    SPP; a course heading (``heading = 'gnss'``, forward axis assumed along the velocity)
    starts 90 deg off and the integrity monitor reports the divergence it causes."""
    d, pvt, _, gen = walk
    truth = gen.make_walk_imu(UBX, tmp_path / "out" / "walk_imu.csv", seed=2, pvt=pvt, yaw_offset_deg=90.0)
    txt = EXAMPLE.read_text().replace("plots = true", "plots = false").replace(
        'path = "../../shared/data/ubx-2025-08-28/gnss_1730.ubx"', f'path = "{UBX}"')
    out = {}
    for h in ("search", "gnss"):
        p = tmp_path / f"p_{h}.toml"
        p.write_text(txt.replace('heading = "search"', f'heading = "{h}"'))
        out[h] = process(load_process_config(p))
    res = out["search"]
    e_s, e_f, yaw_rms = _check_common(res, pvt, (tmp_path, pvt, truth, gen), max_rms=2.0)
    assert yaw_rms < 5.0
    bad = out["gnss"]
    _, d_f, _, inv = _errors(bad, pvt)
    assert abs(bad.stats["init"]["heading_deg"] - res.stats["init"]["heading_deg"]) > 60
    assert bad.stats["init"]["integrity"]["n_divergence"] >= 1
    print(f"sideways: search {e_f:.2f} m (SPP {e_s:.2f}); course heading {rms3d(d_f):.2f} m, "
          f"{bad.stats['init']['integrity']['n_divergence']} divergence events")


def test_walk_min_speed_default_and_user_setting_overridden(walk, tmp_path):
    """``init.min_speed`` not written: the platform preset (a walk is inferred pedestrian,
    0.5 m/s) applies and no fallback is needed. Written as a car's 2 m/s on a walk: the
    course epochs above a walking pace (0.7 m/s) are used, and since that overrides the
    user's own setting it is a ``WARNING`` line and exit 3 (issue: never a quiet remark),
    while the solution stays never worse than SPP."""
    d, pvt, truth, gen = walk
    from deepnav.cli.process import process_warnings
    from deepnav.process import summary_text
    txt = EXAMPLE.read_text().replace("plots = true", "plots = false").replace(
        'path = "../../shared/data/ubx-2025-08-28/gnss_1730.ubx"', f'path = "{UBX}"')
    txt = txt.replace('heading = "search"', 'heading = "gnss"')
    p = d / "p_default_speed.toml"
    p.write_text(txt.replace('min_speed = "0.8 m/s"', ""))
    res = process(load_process_config(p))
    assert res.stats["init"]["presets"]["platform"] == {"value": "pedestrian", "source": "inferred",
                                                        "why": res.stats["init"]["presets"]["platform"]["why"]}
    assert res.config.init.min_speed == 0.5 and "min_speed_fallback_m_s" not in res.stats["init"]
    assert not any("min_speed" in w for w in process_warnings(res))
    p2 = d / "p_car_speed.toml"
    p2.write_text(txt.replace('min_speed = "0.8 m/s"', 'min_speed = "2 m/s"'))
    res2 = process(load_process_config(p2))
    assert res2.config.init.min_speed == 2.0
    assert res2.stats["init"]["min_speed_fallback_m_s"] == 0.7
    assert any(line.startswith("WARNING: no GNSS speed above init.min_speed") for line in summary_text(res2).splitlines())
    assert any("init.min_speed = 2.0" in w for w in process_warnings(res2))          # exit 3
    _check_common(res2, pvt, walk, max_rms=2.5)
