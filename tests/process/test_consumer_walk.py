"""The consumer hand-held walk, defaults only: a Monte Carlo over 20 seeds of
``examples/make_synthetic_walk_imu.make_consumer_walk`` (gyro biases 0.1-0.3 deg/s,
accelerometer biases 10-30 mg, scale factors 0.5-2 %, cross-axis 0.5-1 deg, ARW 0.2-0.5
deg/sqrt(h), VRW 0.05-0.2 m/s/sqrt(h), bias instability, hand tremor and wander, part of
the walk held sideways, 6-9 ms steps, dropped samples) on the REAL u-blox walk's GNSS
measurements and trajectory, processed by ``examples/describe/ubx_walk_consumer.toml`` —
a config that describes the data plus ``platform = "pedestrian"``, ``grade = "consumer"``
— with GNSS withheld 15 s twice (25 s and 70 s after the start, the data author's
protocol).

Truth is the trajectory the IMU was made from (the receiver's NAV-PVT, splined); every
broadcast solution sits at a constant datum offset from it (E +6.6, N +4.3, U -4.7 m), so
the coasting figure is the *growth* of the horizontal error over each window (error at
its last epoch minus error at the last updated epoch before it), which the offset does
not enter. Velocity NEES uses the filter's own posterior covariance (velocity block) at
every epoch against the truth velocity (finite difference of the truth positions).
"""
from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import chi2

from .conftest import DATA

ROOT = Path(__file__).resolve().parents[2]
UBX = (DATA / "ubx-2025-08-28" / "gnss_1730.ubx").resolve()
CONFIG = ROOT / "examples" / "describe" / "ubx_walk_consumer.toml"
SEEDS = range(1, 1 + int(os.environ.get("DEEPNAV_WALK_SEEDS", "20")))   # the issue asks >= 20


def _gen():
    spec = importlib.util.spec_from_file_location("make_synthetic_walk_imu", ROOT / "examples"
                                                  / "make_synthetic_walk_imu.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _config(d: Path, imu_csv: Path, extra: dict | None = None) -> Path:
    """The shipped describing config, pointed at ``imu_csv`` and the shared log; ``extra``
    {"[section]": "key = value" lines} appended to a section."""
    txt = CONFIG.read_text().replace('path = "../out/consumer_walk_imu.csv"', f'path = "{imu_csv}"')
    txt = txt.replace('path = "../../../shared/data/ubx-2025-08-28/gnss_1730.ubx"', f'path = "{UBX}"')
    txt = txt.replace("[run]\n", "[run]\nplots = false\n")
    for sec, lines in (extra or {}).items():
        if sec in txt:
            txt = txt.replace(sec + "\n", sec + "\n" + lines + "\n")
        else:
            txt += f"\n{sec}\n{lines}\n"
    p = d / f"c_{abs(hash(str(extra))) % 10**8}.toml"
    p.write_text(txt)
    return p


def walk_metrics(truth, res) -> dict:
    """Growth per outage window (m), heading error 30 s after walking starts (deg),
    velocity NEES per epoch (3 dof), divergences."""
    from deepnav.attitude import euler_from_dcm_nb
    from deepnav.earth import dcm_en_ned, ecef_to_geodetic
    from deepnav.process.geometry import _enu_of
    rec = res.forward
    t_ep = res.spp.sow[np.asarray(res.ep_rows)]
    j = np.clip(np.searchsorted(truth["t"], t_ep - 1e-6), 0, truth["t"].size - 1)
    C = _enu_of(truth["r_e"][j])
    e = np.einsum("kji,kj->ki", C, rec.ep_r - truth["r_e"][j])
    growth, nees_g = [], []
    L = rec.layout
    for a, b in res.config.outage.all_windows():
        inside = np.flatnonzero((t_ep >= a) & (t_ep <= b + 0.01))
        before = np.flatnonzero(t_ep < a)
        k1, k0 = inside[-1], before[-1]
        g = e[k1, :2] - e[k0, :2]
        growth.append(float(np.hypot(*g)))
        # the filter's own prediction of that growth: the horizontal position covariance
        # added over the coast, P_end - P_start (ENU), the start error carried unchanged
        Ce = C[k1][:, :2]
        dP = Ce.T @ (rec.Pp[k1][L.pos, L.pos] - rec.Pp[k0][L.pos, L.pos]) @ Ce
        nees_g.append(float(g @ np.linalg.solve(dP, g)))
    lat, lon, _ = ecef_to_geodetic(rec.ep_r)
    Cne = np.swapaxes(dcm_en_ned(lat, lon), -1, -2)
    dyaw = np.degrees(np.angle(np.exp(1j * (euler_from_dcm_nb(Cne @ rec.ep_C)[2]
                                            - euler_from_dcm_nb(Cne @ truth["C_eb"][j])[2]))))
    k30 = int(np.argmin(np.abs(t_ep - (truth["t_walk"] + 30.0))))
    tt, rr = truth["t"], truth["r_e"]
    tm = 0.5 * (tt[1:] + tt[:-1])
    v_t = np.stack([np.interp(t_ep, tm, np.diff(rr[:, i]) / np.diff(tt)) for i in range(3)], 1)
    Pv = rec.Pp[:, L.vel, L.vel]
    dv = rec.ep_v - v_t
    nees = np.einsum("ki,kij,kj->k", dv, np.linalg.inv(Pv), dv)
    return {"growth": growth, "nees_growth": nees_g, "dyaw30": float(dyaw[k30]), "nees_v": nees,
            "ndiv": res.stats["init"]["integrity"]["n_divergence"],
            "adapt": res.stats["init"].get("noise_adaptation", {}).get("stage", 0)}


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    if not UBX.is_file():
        pytest.skip(f"real data not found: {UBX} (../shared/data absent)")
    from deepnav.gnss.ubx import read_ubx
    from deepnav.process import load_process_config, process
    gen = _gen()
    pvt = read_ubx(UBX).pvt
    d = tmp_path_factory.mktemp("consumer_walk")
    out = {"default": [], "true_noise": [], "truth": []}
    for s in SEEDS:
        csv = d / f"imu_{s}.csv"
        tr = gen.make_consumer_walk(UBX, csv, seed=s, pvt=pvt)
        out["truth"].append(tr)
        out["default"].append(walk_metrics(tr, process(load_process_config(_config(d, csv)))))
        # the same filter told the truth's own white noise and bias instability, no adaptation
        er, c = tr["errors"], gen.CONSUMER
        extra = {"[imu]": (f'arw = "{er["arw"] * 180 / np.pi * 60:.6f} deg/sqrt(h)"\n'
                           f'vrw = "{er["vrw"] * 60:.6f} m/s/sqrt(h)"\n'
                           f'gyro_bi = "{c["gyro_bi_deg_s"] * 3600:.3f} deg/h"\n'
                           f'accel_bi = "{c["accel_bi_mg"]:.3f} mg"\nbi_tau = "{c["bi_tau_s"]:.1f} s"'),
                 "[filter]": "adapt_noise = false"}
        out["true_noise"].append(walk_metrics(tr, process(load_process_config(_config(d, csv, extra)))))
    out["dir"], out["gen"], out["pvt"] = d, gen, pvt
    return out


@pytest.mark.montecarlo
def test_consumer_walk_coasts_heading_and_consistency(campaign):
    """Defaults + pedestrian + consumer, 20 seeds: horizontal growth over each 15-s window
    <= 3 m mean and <= 5 m at the 95th percentile; no divergence; heading within 5 deg of
    the truth 30 s after walking starts in every run; the coasts' NEES in band."""
    runs = campaign["default"]
    g = np.array([x for r in runs for x in r["growth"]])
    print(f"growth mean {g.mean():.2f} m, p95 {np.percentile(g, 95):.2f} m, max {g.max():.2f} m; heading at +30 s "
          f"max |err| {max(abs(r['dyaw30']) for r in runs):.2f} deg")
    assert g.size == 2 * len(SEEDS)
    assert g.mean() <= 3.0 and np.percentile(g, 95) <= 5.0
    assert all(r["ndiv"] == 0 for r in runs)
    assert all(abs(r["dyaw30"]) <= 5.0 for r in runs), [round(r["dyaw30"], 2) for r in runs]
    # consistency of the coasts: each window's horizontal growth against the growth the
    # filter predicts for it (2 dof); the mean over all windows inside the 99 % band of
    # chi2(2 W) / W. (A per-epoch velocity NEES against this truth would measure the
    # truth's own error as well: the splined NAV-PVT velocity misses the real walker's
    # step motion that the real Doppler sees, a few cm/s; printed, not judged.)
    ng = np.array([x for r in runs for x in r["nees_growth"]])
    lo, hi = chi2.ppf([0.005, 0.995], 2 * ng.size) / ng.size
    K = min(r["nees_v"].size for r in runs)
    mv = float(np.mean([r["nees_v"][:K] for r in runs]))
    print(f"coast NEES (2 dof): mean {ng.mean():.2f} over {ng.size} windows, band [{lo:.2f}, {hi:.2f}]; "
          f"velocity NEES (3 dof, against the splined truth) {mv:.2f}")
    assert lo <= ng.mean() <= hi


@pytest.mark.montecarlo
def test_adaptation_never_degrades_coasts_vs_true_noise(campaign):
    """The defaults (grade noise, staged adaptation) against the same filter told each
    run's TRUE white noise and bias instability with the adaptation off: the mean coast
    growth of the defaults is at most 10 % worse (issue: "never makes a 15-s coast worse
    than the filter with the true noise by more than 10 %")."""
    gd = np.array([x for r in campaign["default"] for x in r["growth"]])
    gt = np.array([x for r in campaign["true_noise"] for x in r["growth"]])
    print(f"growth mean: defaults {gd.mean():.2f} m, true noise {gt.mean():.2f} m")
    assert gd.mean() <= 1.10 * gt.mean()


def test_first_pass_inconsistent_does_not_degrade_coasts(campaign):
    """The x256 case: a recording whose first pass is inconsistent must not come out with
    its coasts degraded by the adaptation. Here the config claims a gyro bias of 5 deg/h
    (a datasheet's in-run figure) for a device whose biases are 0.1-0.3 deg/s — the real
    walk's first pass was inconsistent the same way (a far too tight gyro prior). The old
    adaptation answered with the IMU white noise x4^k up to x256 (the real walk's 15-s
    coasts then grew 49-121 m). Now the white noise never grows past x4, what the bounds
    cannot fix is a WARNING (exit 3), and the coasts are no worse than without any
    adaptation (within 10 % + 0.3 m)."""
    from deepnav.cli.process import process_warnings
    from deepnav.process import load_process_config, process
    d = campaign["dir"]
    off, on, stages = [], [], []
    for s in (1, 2, 3):
        csv = d / f"imu_{s}.csv"
        tr = campaign["truth"][s - 1]
        res = process(load_process_config(_config(d, csv, {"[imu]": 'gyro_bias = "5 deg/h"'})))
        na = res.stats["init"]["noise_adaptation"]
        stages.append(na)
        on.append(walk_metrics(tr, res)["growth"])
        if not na["consistent"]:
            assert any("still inconsistent" in w for w in process_warnings(res))
        r0 = process(load_process_config(_config(d, csv, {"[imu]": 'gyro_bias = "5 deg/h"',
                                                          "[filter]": "adapt_noise = false"})))
        off.append(walk_metrics(tr, r0)["growth"])
    g0, g1 = np.mean(off), np.mean(on)
    print(f"growth with a 5 deg/h gyro prior: no adaptation {g0:.2f} m, adaptation {g1:.2f} m; "
          f"{[(n['stage'], n['r_scaled'], n['bi_factor'], n['white_factor'], n['consistent']) for n in stages]}")
    assert any(n["stage"] > 0 for n in stages)            # the first pass was inconsistent
    assert all(n["white_factor"] <= 4.0 for n in stages)
    assert g1 <= 1.10 * g0 + 0.3


def test_heading_search_same_heading_whatever_the_options(campaign):
    """The pedestrian heading search converges to the same heading, within 5 deg of the
    truth 30 s after walking starts, whatever else is set (item 4): other minimum speeds,
    no static gyro prior, the other layouts, robust weighting off, adaptation off."""
    from deepnav.process import load_process_config, process
    d = campaign["dir"]
    s = min(4, len(SEEDS))
    csv = d / f"imu_{s}.csv"
    tr = campaign["truth"][s - 1]
    variants = [{"[init]": 'min_speed = "0.8 m/s"'}, {"[init]": "static_bias_prior = false"},
                {"[filter]": 'layout = "bias17"'}, {"[filter]": 'layout = "paper38"'},
                {"[filter]": "huber_k = 0.0\nadapt_noise = false"}, {"[init]": 'min_static = "10 s"'}]
    errs = []
    for v in variants:
        res = process(load_process_config(_config(d, csv, v)))
        assert res.stats["init"]["heading_source"].startswith("search")
        assert res.stats["init"]["search_hypotheses"]                  # the weights are reported
        errs.append(walk_metrics(tr, res)["dyaw30"])
    print("heading error at walk + 30 s per variant (deg):", np.round(errs, 2))
    assert np.max(np.abs(errs)) <= 5.0
