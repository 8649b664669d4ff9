"""Strapdown inertial navigation (launch-inertial frame and ECEF)."""
from .strapdown import NavStates, compensation_arrays, strapdown_e, strapdown_l

__all__ = ["NavStates", "compensation_arrays", "strapdown_e", "strapdown_l"]
