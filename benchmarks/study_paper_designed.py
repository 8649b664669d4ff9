"""What each choice of the `paper-designed` preset buys (not a test): the design path's
3-sigma of every claim over its window, divided by its bound, on the designed flight with
one choice undone at a time (docs/excitation_design.md section 8).

    PYTHONPATH=src .venv/bin/python benchmarks/study_paper_designed.py
"""
from __future__ import annotations

import dataclasses

from deepnav.analysis.claims import CLAIMS
from deepnav.analysis.design import DesignProblem, claim_targets
from deepnav.scenarios.config import load_scenario


def main():
    sc = load_scenario("paper-designed")
    base = load_scenario("paper")
    prob = DesignProblem(sc, targets=claim_targets(sc.duration), dt=1.0)
    p = sc.ballistic
    no_yaw = dataclasses.replace(p, yaw_steps=base.ballistic.yaw_steps)
    cases = [("designed (GEC, 100 Hz)", p, {}),
             ("GPS only", p, {"systems": "G"}), ("GPS + Galileo", p, {"systems": "GE"}),
             ("GPS + BeiDou", p, {"systems": "GC"}), ("GEC at 50 Hz", p, {"rate": 50.0}),
             ("GEC at 10 Hz", p, {"rate": 10.0}), ("no yaw programme (paper's)", no_yaw, {}),
             ("paper-excited flight, GEC", load_scenario("paper-excited").ballistic, {}),
             ("paper flight, GEC", base.ballistic, {})]
    short = ("pos", "vel", "pitch/roll", "yaw", "b_x", "s_x", "k2_x")
    print("| case | " + " | ".join(short) + " | worst |")
    print("|---" * (len(short) + 2) + "|")
    for name, params, kw in cases:
        m = prob.evaluate_params(params, **kw)
        r = [m[t.key] / t.bound for t in prob.targets]
        print(f"| {name} | " + " | ".join(f"{x:.2f}" for x in r) + f" | {max(r):.2f} |")
    assert len(CLAIMS) == len(short)


if __name__ == "__main__":
    main()
