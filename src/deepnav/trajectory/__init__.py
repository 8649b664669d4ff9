"""Truth trajectories: the ballistic preset, segment profiles, and trajectories from a file.

Every generator returns a :class:`Truth` (samples on a uniform grid in the
launch-inertial frame ``l`` plus the exact IMU increments per interval, see
:mod:`deepnav.trajectory.base`):

* :func:`ballistic_truth` (:class:`BallisticParams`, :class:`Stage`, :class:`AngleStep`):
  the paper's high-dynamic vehicle.
* :func:`segment_truth` (:class:`Straight`, :class:`Accelerate`, :class:`Turn`,
  :class:`Climb`, :class:`Maneuver`): aircraft and ground-vehicle profiles.
* :func:`truth_from_file` / :func:`write_trajectory`: a user's CSV or Parquet time series.
"""
from .ballistic import AngleStep, BallisticParams, Stage, ballistic_truth, stage_times
from .base import Truth
from .from_file import TrajectoryFileError, read_trajectory_table, truth_from_file, truth_from_table, write_trajectory
from .segments import (
                        Accelerate,
                        Climb,
                        Maneuver,
                        Straight,
                        Turn,
                        aircraft_demo_segments,
                        ground_demo_segments,
                        segment_truth,
)

__all__ = [
    "Truth",
    "AngleStep", "BallisticParams", "Stage", "ballistic_truth", "stage_times",
    "Accelerate", "Climb", "Maneuver", "Straight", "Turn", "segment_truth",
    "aircraft_demo_segments", "ground_demo_segments",
    "TrajectoryFileError", "read_trajectory_table", "truth_from_file", "truth_from_table",
    "write_trajectory",
]
