"""Tracking thresholds of the deep-coupling variants, one verdict at a time (the figures of
README "Thresholds defined properly" and docs/deep.md "Designed detectors").

    python benchmarks/study_deep_thresholds.py VARIANTS VERDICT [OUT.json]

VARIANTS: comma-separated labels of ``deepnav.deep.THRESHOLD_VARIANTS`` (e.g.
``aided,ultra-known``); VERDICT: ``truth``, ``detector`` or ``both``. Calls
``deepnav.deep.threshold_study`` exactly as ``deepnav deep`` does (paper scenario, 3 seeds
from base seed 11, boost 0-150 s, 0.5-dB bisection from -30 dB, p_fa = 1e-3 per second,
unaided loop at 18 Hz = the dynamics study's narrowest), for one verdict, so the runs can
be split over processes. Each variant x verdict takes 1-20 min on one core.
"""
import json
import sys
import time

from deepnav import deep as dp
from deepnav.scenarios.config import load_scenario


def main(argv):
    if len(argv) < 2 or argv[1] not in ("truth", "detector", "both"):
        print(__doc__)
        return 2
    modes = tuple(m.strip() for m in argv[0].split(",") if m.strip())
    t0 = time.time()
    r = dp.threshold_study(load_scenario("paper"), n_seeds=3, t_end=150.0, modes=modes, verdicts=(argv[1],),
                           tol=0.5, unaided_bn=18.0, p_fa=1e-3)
    r["wall_s"] = time.time() - t0
    txt = json.dumps(r, indent=1, default=str)
    print(txt)
    if len(argv) > 2:
        with open(argv[2], "x") as f:       # never overwrite
            f.write(txt)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
