"""Truth trajectories: the ballistic preset, segment profiles, and trajectories from a file."""
from .base import Truth

__all__ = ["Truth"]
