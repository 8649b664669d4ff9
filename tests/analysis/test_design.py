"""Excitation design: the trajectory class, the fast flight, a tiny search, the scenario
file it writes and the CLI's bad-input path."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from deepnav.analysis.design import DesignProblem, Target, pareto_front, run_design, scenario_toml
from deepnav.constants import G0
from deepnav.imu.model import PARAM_NAMES
from deepnav.scenarios.config import load_scenario
from deepnav.trajectory.ballistic import ballistic_truth
from deepnav.trajectory.ballistic_class import ExcitationClass, fast_flight


def test_fast_flight_matches_ballistic_truth():
    p = dataclasses.replace(load_scenario("paper").ballistic, duration=100.0)
    ff = fast_flight(p, 100.0, 0.1)
    tr = ballistic_truth(p, 200.0)
    assert np.abs(ff.r_l - tr.r_l[::20]).max() < 1e-3          # m (5e-6 measured)
    assert np.abs(ff.v_l - tr.v_l[::20]).max() < 1e-4          # m/s
    # step means against the true increments over the same 0.1 s (Simpson vs Gauss-Legendre)
    f_true = tr.dv_b.reshape(-1, 20, 3).sum(1) / 0.1
    assert np.abs(ff.f_b - f_true).max() < 1e-3                # m/s^2 (2.5e-4: the tail-off kinks)
    assert ff.f_peak / G0 == pytest.approx(tr.meta["peak_g"], rel=1e-3)


def test_class_limits_by_construction():
    c = ExcitationClass(n_pulses=3, g_max=8.0, jerk_max=100.0)
    rng = np.random.default_rng(3)
    for _ in range(20):
        z = rng.uniform(0, 1, c.dim)
        p = c.params(z)
        assert len(p.stages) == 3
        assert p.stages[0].accel0 >= c.min_liftoff_g * G0 - 1e-9
        for st in p.stages:
            a_end = st.accel0 / st.mass_ratio
            assert a_end <= 8.0 * G0 * (1 + 1e-12)
            # raised-cosine tail-off jerk pi a / (2 ramp) equals the limit
            assert math.pi * a_end / (2 * st.ramp_down) == pytest.approx(100.0)
            assert st.ramp_up + st.ramp_down <= st.burn_time
    with pytest.raises(ValueError):
        ExcitationClass(n_pulses=0)


def test_tiny_search_and_scenario_file(tmp_path):
    sc = load_scenario("paper")
    cls = ExcitationClass(n_pulses=1, t_powered_max=60.0, base=sc.ballistic, burn=(10.0, 50.0))
    prob = DesignProblem(sc, cls, (Target("s_x", 30.0, 2e-5), Target("k2_x", 30.0, 1e-7)), dt=0.5)
    base = prob.evaluate_params(dataclasses.replace(sc.ballistic))
    res = run_design(prob, popsize=2, maxiter=1, local_maxfev=6, seed=2)
    assert res.n_global == 2 * cls.dim * 2 and res.n_local >= 1
    assert len(res.history) == res.n_global + res.n_local
    best = min(h["objective"] for h in res.history)
    inside = [h["objective"] for h in res.history if h.get("violation", 1.0) == 0.0]
    outside = [h["objective"] for h in res.history if h.get("violation", 1.0) > 0.0]
    assert inside and outside
    assert min(outside) > max(inside)      # a flight outside the limits never wins
    assert res.metrics["objective"] == pytest.approx(best)
    assert res.metrics["objective"] == pytest.approx(max(res.metrics["s_x_3sigma_30s"] / 2e-5,
                                                         res.metrics["k2_x_3sigma_30s"] / 1e-7)) \
        or res.metrics["violation"] > 0
    assert base["s_x_3sigma_30s"] > 0
    front = pareto_front(res.history, "peak_g", "s_x_3sigma_30s")
    assert front.ndim == 2 and np.all(np.diff(front[:, 1]) < 0) if len(front) > 1 else True
    # the scenario file round-trips through the loader to the same flight
    path = tmp_path / "best.toml"
    path.write_text(scenario_toml(res.params, "tiny", "tiny search"))
    sc2 = load_scenario(path)
    assert sc2.name == "tiny" and sc2.imu == sc.imu and sc2.filter == sc.filter
    for a, b in zip(sc2.ballistic.stages, res.params.stages):
        for f in ("burn_time", "accel0", "mass_ratio", "ramp_up", "ramp_down", "coast_after"):
            assert getattr(a, f) == pytest.approx(getattr(b, f), rel=1e-5, abs=1e-9)
    assert len(sc2.ballistic.pitch_steps) == len(res.params.pitch_steps)
    ff = fast_flight(sc2.ballistic, 30.0, 0.5)
    assert ff.f_peak <= cls.g_max * G0 * 1.001


def test_excitation_helps_on_a_known_case():
    # a constant specific force makes b + s f + k2 f^2 a single number: k2 stays at its
    # prior (2.04e-6 at 3-sigma) however long the burn; two levels with a coast between
    # separate the three (measured: k2 3.5x, s 1.8x better at 60 s)
    sc = load_scenario("paper")
    prob = DesignProblem(sc, targets=(Target("s_x", 60.0, 2e-5), Target("k2_x", 60.0, 1e-7)), dt=0.5)
    from deepnav.trajectory.ballistic import Stage
    flat = dataclasses.replace(sc.ballistic, stages=(Stage(60.0, 2.0 * G0, 1.0),))
    pulsed = dataclasses.replace(sc.ballistic, stages=(Stage(20.0, 9.0 * G0, 1.0, 0.0, 1.0, 10.0),
                                                       Stage(25.0, 5.0 * G0, 1.0, 0.6, 0.6, 0.0)))
    a, b = prob.evaluate_params(flat), prob.evaluate_params(pulsed)
    assert b["s_x_3sigma_60s"] < 0.7 * a["s_x_3sigma_60s"]
    assert b["k2_x_3sigma_60s"] < 0.5 * a["k2_x_3sigma_60s"]
    prior = 3 * sc.imu.sigma_vector()[PARAM_NAMES.index("k2_x")]
    assert a["k2_x_3sigma_60s"] == pytest.approx(prior, rel=2e-2)


def test_cli_bad_target_exit_2(tmp_path):
    from typer.testing import CliRunner

    from deepnav.cli.main import app
    r = CliRunner().invoke(app, ["design", "-o", str(tmp_path / "o"), "--target", "s_x:100"])
    assert r.exit_code == 2
    assert "LABEL@TIME:BOUND" in r.output
    assert not (tmp_path / "o").exists()
    r = CliRunner().invoke(app, ["design", "-o", str(tmp_path / "o"), "--target", "nope@100:1e-5"])
    assert r.exit_code == 2 and "not a state" in r.output


def test_paper_excited_preset_full_filter_agrees_with_design():
    # the preset written by the search, run through the full pipeline (truth at 200 Hz,
    # IMU, GNSS observables, receiver, closed-loop filter) over 0-100 s: the filter's
    # own 3-sigma at 100 s is the design path's to < 1 %, and s_x is below the paper's bound
    from deepnav import pipeline
    sc = load_scenario("paper-excited")
    sc = dataclasses.replace(sc, duration=100.0, ballistic=dataclasses.replace(sc.ballistic, duration=100.0))
    rr = pipeline.run(sc)
    j = np.searchsorted(rr.result.t, 100.0)
    L = sc.filter.layout
    s3 = {lab: 3 * rr.result.sigma[j, L.labels.index(lab)] for lab in ("s_x", "k2_x")}
    prob = DesignProblem(load_scenario("paper"), targets=(Target("s_x", 100.0, 2e-5), Target("k2_x", 100.0, 1e-7)),
                         dt=0.5)
    m = prob.evaluate_params(load_scenario("paper-excited").ballistic)
    assert m["violation"] == 0.0 and m["peak_g"] <= 10.0 + 1e-6
    assert s3["s_x"] == pytest.approx(m["s_x_3sigma_100s"], rel=1e-2)
    assert s3["k2_x"] == pytest.approx(m["k2_x_3sigma_100s"], rel=1e-2)
    assert s3["s_x"] < 2e-5
    # against the paper preset's 7.5e-5 and 1.27e-6 (README): 5x and 10x better
    assert s3["s_x"] < 7.53e-5 / 4 and s3["k2_x"] < 1.27e-6 / 8


def test_cli_tiny_run_writes_outputs(tmp_path):
    import json

    from typer.testing import CliRunner

    from deepnav.cli.main import app
    out = tmp_path / "d"
    r = CliRunner().invoke(app, ["design", "-o", str(out), "--pulses", "1", "--popsize", "1", "--maxiter", "1",
                                 "--local-maxfev", "2", "--target", "s_x@20:2e-5", "--no-sensitivity",
                                 "--t-powered-max", "60", "--name", "tiny"])
    assert r.exit_code == 0, r.output
    for f in ("best.toml", "history.csv", "pareto.png", "sigma.png", "results.json"):
        assert (out / f).is_file(), f
    res = json.loads((out / "results.json").read_text())
    assert res["evaluations"] == res["n_global"] + res["n_local"] >= 2 * 8
    assert load_scenario(out / "best.toml").name == "tiny"


def test_window_and_combined_targets_against_the_sigma_history():
    """A window target is the largest 3-sigma over [t, t_end] of the same history the
    point target samples; 'pos' is 3 sqrt(sum sigma^2) of dr, 'att_pitch_roll' the larger
    of phi_x and phi_z; the claims' targets carry the claims' windows and SI bounds."""
    from deepnav.analysis.claims import CLAIMS
    from deepnav.analysis.design import claim_targets, target_series, target_value
    sc = load_scenario("paper")
    tgs = claim_targets(800.0)
    assert [t.bound for t in tgs] == [c.bound_si for c in CLAIMS]
    assert [(t.t, t.t_end) for t in tgs] == [(c.t_start, c.t_end or 800.0) for c in CLAIMS]
    prob = DesignProblem(sc, targets=tgs, dt=1.0)
    _, cr = prob.covariance(sc.ballistic)
    L = cr.layout.labels
    sig = cr.sigma
    win = (cr.t >= 100.0 - 1e-9) & (cr.t <= 800.0 + 1e-9)
    pos = 3 * np.sqrt((sig[:, [L.index(f"dr_{a}") for a in "xyz"]] ** 2).sum(1))
    assert target_value(cr, tgs[0]) == pytest.approx(pos[win].max(), rel=1e-12)
    pr = 3 * np.maximum(sig[:, L.index("phi_x")], sig[:, L.index("phi_z")])
    np.testing.assert_allclose(target_series(cr, tgs[2]), pr, rtol=1e-12)
    bx = 3 * sig[:, L.index("b_x")]
    w2 = (cr.t >= 300.0 - 1e-9) & (cr.t <= 600.0 + 1e-9)
    assert target_value(cr, tgs[4]) == pytest.approx(bx[w2].max(), rel=1e-12)
    # a point target is the window's first value
    assert target_value(cr, Target("k2_x", 100.0, 1e-7)) == pytest.approx(cr.sigma3_at("k2_x", 100.0), rel=1e-12)


def test_yaw_throttle_and_receiver_choices():
    """The class's optional components: a yaw step and its return, throttled ramps whose
    jerk is the limit (never through zero), and categorical receiver choices; more
    constellations and a higher rate never worsen the covariance (information adds)."""
    sc = load_scenario("paper")
    c = ExcitationClass(yaw_programme=True, throttle=True, systems=("G", "GEC"), rates=(10.0, 100.0),
                        base=sc.ballistic)
    assert c.dim == 4 * 3 + 4 + 4 + 2
    rng = np.random.default_rng(7)
    seen = set()
    for _ in range(30):
        z = rng.uniform(0, 1, c.dim)
        z[3] = 0.05                        # first coast drawn below 0: a throttled ramp
        p = c.params(z)
        st = p.stages
        assert st[0].throttle_next and st[0].coast_after == 0.0 and st[1].ramp_up == st[0].ramp_down
        da = abs(st[1].accel0 - st[0].accel0 / st[0].mass_ratio)
        assert st[0].ramp_down == pytest.approx(max(0.2, math.pi * da / (2 * c.jerk_max)))
        ff = fast_flight(p, 160.0, 0.1)
        assert ff.jerk_peak <= 1.1 * c.jerk_max
        y = [s for s in p.yaw_steps if s.t0 < 200.0]
        assert len(y) == 2 and y[1].t0 == pytest.approx(y[0].t0 + y[0].duration)
        assert y[1].duration == y[0].duration and abs(y[1].delta) <= abs(y[0].delta) + 1e-12
        seen.add(c.receiver(z))
    assert seen == {("G", 10.0), ("G", 100.0), ("GEC", 10.0), ("GEC", 100.0)}
    prob = DesignProblem(sc, targets=(Target("k2_x", 100.0, 1e-7), Target("att_pitch_roll", 100.0, 2.9e-4, 200.0)),
                         dt=1.0)
    m = {rx: prob.evaluate_params(sc.ballistic, systems=rx[0], rate=rx[1])
         for rx in (("G", 10.0), ("G", 100.0), ("GEC", 100.0))}
    k = "k2_x_3sigma_100s"
    assert m[("GEC", 100.0)][k] < m[("G", 100.0)][k] < m[("G", 10.0)][k]
    assert m[("GEC", 100.0)]["mean_sats"] > 2.5 * m[("G", 100.0)]["mean_sats"]


def test_cli_window_targets_and_choices_parsed():
    from deepnav.cli.design import parse_choices, parse_target
    tg = parse_target("att_pitch_roll@100-800:2.9e-4")
    assert (tg.label, tg.t, tg.t_end, tg.bound) == ("att_pitch_roll", 100.0, 800.0, 2.9e-4)
    assert tg.key == "att_pitch_roll_3sigma_100-800s"
    for bad in ("s_x@200-100:1e-5", "s_x@100-inf:1e-5", "s_x@100:-1"):
        with pytest.raises(ValueError, match="--target"):
            parse_target(bad)
    assert parse_choices("--systems", "G, GE,GEC", str) == ("G", "GE", "GEC")
    assert parse_choices("--rates", "10,100", float) == (10.0, 100.0)
    for opt, txt, kind in (("--systems", "GR", str), ("--systems", "GG", str), ("--rates", "0,10", float),
                           ("--rates", "x", float), ("--systems", ",", str)):
        with pytest.raises(ValueError, match=opt):
            parse_choices(opt, txt, kind)


def test_paper_designed_preset_meets_every_claim_at_3_sigma():
    """The preset written by `deepnav design --claims --yaw --throttle --systems ... --rates ...`:
    on the design path every claim's 3-sigma over its window is below 0.92 of its bound,
    and the full pipeline (truth, IMU, GEC observables at 100 Hz, closed-loop filter) over
    0-150 s gives the design path's k2_x, s_x and tilt 3-sigma at 100-150 s to 2 %."""
    from deepnav import pipeline
    from deepnav.analysis.design import claim_targets, target_value
    sc = load_scenario("paper-designed")
    assert sc.gnss.systems == "GEC" and sc.gnss.rate == 100.0 and sc.ballistic.stages[0].throttle_next
    prob = DesignProblem(sc, targets=claim_targets(sc.duration), dt=1.0)
    m = prob.evaluate_params(sc.ballistic)
    assert m["violation"] == 0.0 and m["peak_g"] <= 10.0 + 1e-6 and m["jerk_peak"] <= 150.0
    assert m["ratio"] < 0.92, m
    short = dataclasses.replace(sc, duration=150.0, ballistic=dataclasses.replace(sc.ballistic, duration=150.0))
    rr = pipeline.run(short)
    prob150 = DesignProblem(short, targets=(Target("k2_x", 100.0, 1e-7), Target("s_x", 100.0, 2e-5),
                                            Target("att_pitch_roll", 100.0, 2.9e-4, 150.0)), dt=0.5)
    _, cr = prob150.covariance(short.ballistic)
    L = short.filter.layout.labels
    t = rr.result.t
    for lab in ("k2_x", "s_x"):
        full = 3 * rr.result.sigma[np.searchsorted(t, 100.0), L.index(lab)]
        assert full == pytest.approx(cr.sigma3_at(lab, 100.0), rel=2e-2), lab
    w = (t >= 100.0) & (t <= 150.0)
    tilt = 3 * rr.result.sigma[w][:, [L.index("phi_x"), L.index("phi_z")]].max()
    assert tilt == pytest.approx(target_value(cr, prob150.targets[2]), rel=2e-2)


def test_sensitivity_table_on_another_receiver():
    """The factor table on a receiver other than the scenario's (the design's best): every
    factor runs on that receiver's satellites ('half the satellites' halves its own list),
    its baseline is that receiver's covariance, and removing satellites never helps."""
    from deepnav.analysis.design_sensitivity import sensitivity_table
    sc = load_scenario("paper")
    prob = DesignProblem(sc, targets=(Target("k2_x", 60.0, 1e-7),), dt=1.0)
    rows = {r["factor"]: r for r in sensitivity_table(prob, sc.ballistic, ("k2_x",), 60.0,
                                                      factors=("baseline", "half the satellites"), systems="GEC")}
    own = prob.evaluate_params(sc.ballistic, systems="GEC")["k2_x_3sigma_60s"]
    assert rows["baseline"]["k2_x_3sigma"] == pytest.approx(own, rel=1e-12)
    assert rows["half the satellites"]["k2_x_vs_baseline"] > 1.0


def test_design_refuses_a_constellation_the_embedded_source_lacks():
    sc = load_scenario("paper")
    for bad in (("G", "GR"), ("GG",)):
        with pytest.raises(ValueError, match="distinct letters of GEC"):
            DesignProblem(sc, ExcitationClass(systems=bad, base=sc.ballistic), dt=1.0)
