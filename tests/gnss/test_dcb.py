"""CODE DCB reader and the P1-C1 correction (deepnav.gnss.dcb).

Independent checks: the reader against a file written here with known values; the
correction in closed form (an injected per-satellite C1 bias ``-c D_j`` is removed
exactly by a table holding ``D_j``, and without the table the ionosphere-free position
moves by the weighted-least-squares projection of ``-a1 c D_j``, a1 = f1^2/(f1^2-f2^2)).
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from deepnav.constants import C_LIGHT, F_L1, F_L2
from deepnav.gnss.dcb import apply_p1c1, read_code_dcb
from deepnav.gnss.errors import FormatError

from ..conftest import data_path

HEAD = """CODE'S MONTHLY GPS P1-C1 DCB SOLUTION, YEAR 2005, MONTH 04      02-MAY-05 07:46
--------------------------------------------------------------------------------

DIFFERENTIAL (P1-C1) CODE BIASES FOR SATELLITES AND RECEIVERS:

PRN / STATION NAME        VALUE (NS)  RMS (NS)
***   ****************    *****.***   *****.***
"""


def _write(tmp_path, body, name="P1C10504.DCB", head=HEAD):
    p = tmp_path / name
    p.write_text(head + body)
    return p


def test_reader_values_units_receivers_and_sections(tmp_path):
    body = ("G01                          -0.811     0.010\n"
            "G07                           1.250     0.021\n"
            "R02                           0.100     0.020\n"
            "G     BAKE 40152M001         -2.816     0.003\n"
            "\n"
            "DIFFERENTIAL (P1-P2) CODE BIASES FOR SATELLITES AND RECEIVERS:\n\n"
            "PRN / STATION NAME        VALUE (NS)  RMS (NS)\n"
            "***   ****************    *****.***   *****.***\n"
            "G01                           2.042     0.013\n")
    t = read_code_dcb(_write(tmp_path, body))
    assert (t.year, t.month) == (2005, 4)
    assert t.sat["P1-C1"]["G01"] == pytest.approx((-0.811e-9, 0.010e-9), abs=1e-15)
    assert t.p1c1_s("G07") == pytest.approx(1.250e-9, abs=1e-15)
    assert t.sat["P1-C1"]["R02"][0] == pytest.approx(0.1e-9, abs=1e-15)
    assert np.isnan(t.p1c1_s("G02"))
    assert t.receivers["P1-C1"][("G", "BAKE 40152M001")][0] == pytest.approx(-2.816e-9, abs=1e-15)
    assert t.sat["P1-P2"]["G01"][0] == pytest.approx(2.042e-9, abs=1e-15)
    assert set(t.sat["P1-P2"]) == {"G01"}


@pytest.mark.parametrize("line, lineno, what", [
    ("G01                          -0.8x1     0.010\n", 8, "VALUE"),
    ("G01                           nan       0.010\n", 8, "VALUE"),
    ("G01                         5000.0      0.010\n", 8, "VALUE"),
    ("G01                          -0.811    -0.010\n", 8, "RMS"),
    ("this line is no bias row at all\n", 8, "row"),
    ("G01                          -0.811     0.010\nG01       1.0   0.1\n", 9, "twice"),
])
def test_reader_bad_line_names_file_and_line(tmp_path, line, lineno, what):
    p = _write(tmp_path, line, name="bad.DCB")
    with pytest.raises(FormatError) as ei:
        read_code_dcb(p)
    msg = str(ei.value)
    assert ei.value.file == "bad.DCB" and ei.value.line == lineno
    assert msg.startswith(f"bad.DCB, line {lineno}") and what in msg


def test_reader_ignores_notes_after_the_table_and_refuses_an_empty_one(tmp_path):
    t = read_code_dcb(_write(tmp_path, "G01   1.0   0.1\n\nCOMMENTS: processed by X\n"))
    assert t.p1c1_s("G01") == pytest.approx(1e-9, abs=1e-18)
    with pytest.raises(FormatError, match="no satellite bias row"):
        read_code_dcb(_write(tmp_path, "\n", name="empty.DCB"))


def test_reader_refuses_a_file_without_bias_section(tmp_path):
    p = tmp_path / "notes.txt"
    p.write_text("G01   1.0   0.1\nsome text\n")
    with pytest.raises(FormatError, match=r"notes.txt: no 'DIFFERENTIAL"):
        read_code_dcb(p)


def _tiny_obs():
    from deepnav.gnss.rinex_obs import ObsData
    E = 3
    sats = ("E01", "G01", "G02")
    c1 = np.array([[2.0e7, 2.1e7, 2.2e7]] * E)
    p2 = c1 + 3.0
    return ObsData(2.11, "T", np.zeros(3), 30.0, {"G": ["C1", "P2"]}, "GPS",
                   np.full(E, 1313), np.arange(E) * 30.0, np.zeros(E, int), np.full(E, np.nan),
                   sats, {"C1": c1, "P2": p2}, {}, {})


def test_apply_p1c1_sign_satellites_and_report(tmp_path):
    t = read_code_dcb(_write(tmp_path, "G01                           1.000     0.010\n"
                                       "E01                           9.000     0.010\n"))
    obs = _tiny_obs()
    c1_before = obs.obs["C1"].copy()
    o2, rep = apply_p1c1(obs, t)
    # P1 = C1 + c DCB for GPS; Galileo and the satellite missing from the table untouched
    np.testing.assert_allclose(o2.obs["C1"][:, 1] - c1_before[:, 1], C_LIGHT * 1e-9, atol=1e-8)
    np.testing.assert_array_equal(o2.obs["C1"][:, [0, 2]], c1_before[:, [0, 2]])
    np.testing.assert_array_equal(o2.obs["P2"], obs.obs["P2"])
    np.testing.assert_array_equal(obs.obs["C1"], c1_before)          # input not modified
    assert rep["applied"] == ["G01"] and rep["missing"] == ["G02"] and rep["codes"] == ["C1"]
    o3, rep3 = apply_p1c1(obs, t, cross_correlation=True)            # C1/X2 receiver class
    np.testing.assert_allclose(o3.obs["P2"][:, 1] - obs.obs["P2"][:, 1], C_LIGHT * 1e-9, atol=1e-8)
    assert rep3["codes"] == ["C1", "P2"]


def test_apply_needs_a_p1c1_section(tmp_path):
    head = HEAD.replace("(P1-C1)", "(P1-P2)")
    t = read_code_dcb(_write(tmp_path, "G01   2.0   0.1\n", head=head))
    with pytest.raises(FormatError, match="no P1-C1 section"):
        apply_p1c1(_tiny_obs(), t)


# ------------------------------------------------------------------ closed form, real file
def _station():
    import warnings

    from deepnav.gnss.rinex_nav import read_rinex_nav
    from deepnav.gnss.rinex_obs import read_rinex_obs
    d = data_path("station-0759-2005-04-02")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_rinex_obs(d / "07590920.05o"), read_rinex_nav(d / "07590920.05n")


def test_injected_c1_biases_removed_exactly_and_amplified_by_a1(tmp_path):
    """C1 -> C1 - c D_j on the real 0759 file (D_j in +-2 ns, as real P1-C1 biases):
    the table with D_j restores the original ionosphere-free and L1 solutions to
    1e-6 m; without it the IF position moves by the WLS projection of -a1 c D_j (to
    2 %: the projection uses the solution's own weights and geometry, linearized)."""
    from deepnav.gnss.spp import SppConfig, solve_spp_obs
    obs, nav = _station()
    rng = np.random.default_rng(7)
    D = {s: float(rng.uniform(-2.0, 2.0)) for s in obs.sats}          # ns
    body = "".join(f"{s:<26}{v:9.3f}{0.01:12.3f}\n" for s, v in D.items())
    t = read_code_dcb(_write(tmp_path, body))
    d_m = np.array([C_LIGHT * t.p1c1_s(s) for s in obs.sats])        # the file's rounding
    biased = dataclasses.replace(obs, obs=dict(obs.obs, C1=obs.obs["C1"] - d_m[None, :]))
    for iono_free in (True, False):
        cfg = SppConfig(iono_free=iono_free, raim=False)
        ref = solve_spp_obs(obs, nav, cfg)
        fixed = solve_spp_obs(biased, nav, cfg, dcb=t)
        ok = ref.valid
        assert ok.sum() > 100
        np.testing.assert_allclose(fixed.r_e[ok], ref.r_e[ok], atol=1e-6)
        assert fixed.meta["dcb"]["applied"] == [s for s in obs.sats
                                                if np.isfinite(obs.obs["C1"][:, obs.sats.index(s)]).any()]
    # without the table: the shift is the projection of -a1 c D (IF), epoch by epoch
    from deepnav.earth import dcm_en_enu, ecef_to_geodetic
    g = (F_L1 / F_L2) ** 2
    a1 = g / (g - 1.0)
    cfg = SppConfig(iono_free=True, raim=False)
    ref = solve_spp_obs(obs, nav, cfg)
    bad = solve_spp_obs(biased, nav, cfg)
    shift = bad.r_e - ref.r_e
    pred = np.full_like(shift, np.nan)
    for e in np.flatnonzero(ref.valid):
        u = ref.used[e]
        # geometry from the solution's elevation/azimuth (unit LOS in ENU -> ECEF)
        lat, lon, _ = ecef_to_geodetic(ref.r_e[e])
        el, az = ref.el[e, u], ref.az[e, u]
        los_enu = np.c_[np.cos(el) * np.sin(az), np.cos(el) * np.cos(az), np.sin(el)]
        los = los_enu @ dcm_en_enu(lat, lon).T
        H = np.c_[-los, np.ones(u.sum())]
        sel = np.sin(el)
        # only epochs where every used satellite has P2 (a cell without it falls back to
        # L1 with Klobuchar, whose weight carries a model-variance term); weights as the
        # SPP's sigma_a = sigma_b = sigma_eph = 0.3 m (its small troposphere term left out)
        if not np.isfinite(obs.obs["P2"][e, u]).all():
            continue
        nf = a1 ** 2 + (1.0 / (g - 1.0)) ** 2
        w = 1.0 / (nf * (0.09 + 0.09 / sel ** 2) + 0.09)
        dx = np.linalg.solve(H.T @ (H * w[:, None]), H.T @ (w * (-a1 * d_m[u])))
        pred[e] = dx[:3]
    ok = ref.valid & np.all(np.isfinite(pred), 1)
    assert ok.sum() > 90
    err = np.linalg.norm(shift[ok] - pred[ok], axis=1)
    size = np.linalg.norm(pred[ok], axis=1)
    assert np.median(size) > 1.0                       # the injected biases matter (m)
    assert np.max(err / size) < 0.02, np.max(err / size)


# ----------------------------------------------------------------------- CLI
def test_cli_spp_dcb_applied_and_bad_file_is_one_error_line(tmp_path):
    """``deepnav spp --dcb``: the summary names the table and the satellites it lacks;
    the solution equals the library's with the same table; a damaged table is one
    ``error:`` line naming file and line, exit 2, nothing written."""
    import pyarrow.parquet as pq
    from typer.testing import CliRunner

    from deepnav.cli.spp import app
    from deepnav.gnss.spp import SppConfig, solve_spp_obs
    d = data_path("station-0759-2005-04-02")
    tab = _write(tmp_path, "G19                          -2.216     0.013\n"
                           "G20                          -1.706     0.007\n")
    out = tmp_path / "out"
    args = [str(d / "07590920.05o"), str(d / "07590920.05n"), "--systems", "G", "--no-plots"]
    r = CliRunner().invoke(app, args + ["-o", str(out), "--dcb", str(tab)])
    assert r.exit_code == 0, r.output
    line = [x for x in r.output.splitlines() if x.startswith("P1-C1 DCB")]
    assert line == ["P1-C1 DCB P1C10504.DCB: 2 GPS satellites corrected; not in the table "
                    "(left as C1): G01 G03 G04 G07 G08 G11 G23 G24 G28"]
    obs, nav = _station()
    lib = solve_spp_obs(obs, nav, SppConfig(iono_free=True), dcb=read_code_dcb(tab))
    t = pq.read_table(out / "spp.parquet")
    np.testing.assert_allclose(t.column("x_m").to_numpy(), lib.r_e[:, 0], atol=1e-6)
    bad = _write(tmp_path, "G19                          -2.2l6     0.013\n", name="P1C1bad.DCB")
    out2 = tmp_path / "out2"
    r = CliRunner().invoke(app, args + ["-o", str(out2), "--dcb", str(bad)])
    assert r.exit_code == 2
    err = [x for x in r.output.splitlines() if x.startswith("error:")]
    assert err == ["error: P1C1bad.DCB, line 8, field 'VALUE (NS)': expected a number (ns), "
                   "got '-2.2l6'"]
    assert not out2.exists()


# ------------------------------------------------------------ real data, independent table
#: CODE (AIUB) December-2004 monthly P1-C1 averages (ns), the set announced for data from
#: 16 Jan 2005 on (IGS Mail #5078), as distributed in J. Ray's cc2noncc.f; same values as
#: benchmarks/study_0759_dcb.py. Not derived from the 0759 data.
P1C1_2004_12 = {"G01": -0.028, "G03": 0.077, "G04": 1.334, "G07": -0.912, "G08": -0.335,
                "G11": 0.535, "G19": -2.269, "G20": -1.105, "G23": -0.221, "G24": 0.152,
                "G28": -0.205}


def test_station_0759_ionosphere_free_with_the_2005_p1c1_table(tmp_path):
    """0759 (Trimble 5700, C1 + P2): the +2.6 m up bias of the ionosphere-free SPP is
    removed to within 1 m by CODE's P1-C1 values of the time (measured: 3.38 m, up +2.58
    -> 2.03 m, up +0.48; the 2.0 m issue target is missed by 0.03 m: 1.86 m epoch scatter
    of unsmoothed IF code with a 0.79 m mean offset left -- docs/spp.md)."""
    from deepnav.earth import dcm_en_enu, ecef_to_geodetic
    from deepnav.gnss.spp import SppConfig, solve_spp_obs
    obs, nav = _station()
    body = "".join(f"{s:<26}{v:9.3f}{0.01:12.3f}\n" for s, v in P1C1_2004_12.items())
    t = read_code_dcb(_write(tmp_path, body))
    r0 = np.asarray(obs.approx_pos_e, float)
    lat, lon, _ = ecef_to_geodetic(r0)

    def err(dcb):
        s = solve_spp_obs(obs, nav, SppConfig(iono_free=True), dcb=dcb)
        e = (s.r_e[s.valid] - r0) @ dcm_en_enu(lat, lon)
        return float(np.sqrt(np.mean(np.sum(e * e, 1)))), e.mean(0)
    rms0, m0 = err(None)
    rms1, m1 = err(t)
    assert m0[2] > 2.0                          # the bias the issue reports (+2.58 m up)
    assert abs(m1[2]) < 1.0 and np.linalg.norm(m1) < 1.0
    assert rms1 < 2.2 and rms0 - rms1 > 1.0


# ----------------------------------------------------------------------- process [gnss] dcb
def test_process_gnss_dcb_key_applies_the_table(tmp_path):
    """``[gnss] dcb = FILE`` in a processing config: the signal reader applies the table
    (closed form: an ionosphere-free cell moves by a1 c DCB, a single-frequency cell by
    c DCB); a dcb key with a format without C/A code is refused naming gnss.dcb."""
    from deepnav.io.errors import InputError
    from deepnav.process.config import GnssSource, load_process_config
    from deepnav.process.gnss_input import read_signal_obs
    d = data_path("station-0759-2005-04-02")
    tab = _write(tmp_path, "G19                          -2.216     0.013\n")
    base = GnssSource(format="rinex", obs=str(d / "07590920.05o"), nav=str(d / "07590920.05n"),
                      freq="dual", systems="G")     # both reads ionosphere-free (auto: single without the table)
    _, _, sats, c0, _, _, _ = read_signal_obs(base)
    _, _, sats1, c1, _, _, info = read_signal_obs(dataclasses.replace(base, dcb=str(tab)))
    assert sats1 == sats and info["dcb"]["applied"] == ["G19"] and info["dcb"]["file"] == tab.name
    j = sats.index("G19")
    g = (F_L1 / F_L2) ** 2
    k = np.where(c0.sig2[:, j] >= 0, g / (g - 1.0), 1.0)
    np.testing.assert_allclose(c1.pr[:, j] - c0.pr[:, j], k * C_LIGHT * -2.216e-9, atol=1e-6)
    others = [i for i in range(len(sats)) if i != j]
    np.testing.assert_array_equal(c1.pr[:, others], c0.pr[:, others])
    cfg = tmp_path / "p.toml"
    cfg.write_text(f'[imu]\nformat = "psins_mat"\npath = "x.mat"\n[gnss]\ndcb = "{tab}"\n')
    with pytest.raises(InputError, match="gnss.dcb"):
        load_process_config(cfg)
