"""Trajectory figures are written as PNG, atomically."""
import numpy as np

from deepnav.constants import DEG
from deepnav.plots.trajectory import plot_jerk, plot_trajectory_overview, specific_force_jerk
from deepnav.trajectory import Straight, Turn, segment_truth


def test_figures_written(tmp_path):
    tr = segment_truth([Straight(5.0), Turn(45 * DEG, rate=5 * DEG)], 30 * DEG, 10 * DEG, 100.0,
                       0.0, speed0=50.0, rate_hz=20.0)
    paths = plot_trajectory_overview(tr, tmp_path / "figs", prefix="demo")
    assert len(paths) == 4
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    plot_jerk(tr, tmp_path / "j.png", log_y=True)
    assert sorted(x.name for x in tmp_path.iterdir()) == ["figs", "j.png"]
    assert not [x for x in (tmp_path / "figs").iterdir() if x.name.startswith(".")]
    j = specific_force_jerk(tr)
    assert j.shape == tr.t.shape and np.all(np.isfinite(j))
