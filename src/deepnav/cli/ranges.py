"""Range checks of numeric CLI options, made before any work (issue 21 item 5). Each helper
raises ``ValueError`` with the option's name (``--pfa: ...``): the commands turn it into one
``error:`` line and exit 2, nothing written.

Bounds: a probability in the open interval (0, 1); an elevation mask finite in [0, 90) deg
(90 deg or more leaves no satellite; a negative mask admits satellites below the horizon,
whose signals a receiver cannot track)."""
from __future__ import annotations

import math

__all__ = ["check_probability", "check_el_mask", "check_spp_options", "check_positive", "check_acquire_options",
           "check_design_options"]


def _finite(name: str, v) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {v!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name}: expected a finite number, got {v!r}")
    return x


def check_probability(name: str, p) -> float:
    """``p`` finite and in the open interval (0, 1)."""
    x = _finite(name, p)
    if not 0.0 < x < 1.0:
        raise ValueError(f"{name}: a probability must be in the open interval (0, 1), got {p!r}")
    return x


def check_el_mask(name: str, deg) -> float:
    """An elevation mask finite and in [0, 90) deg."""
    x = _finite(name, deg)
    if not 0.0 <= x < 90.0:
        raise ValueError(f"{name}: an elevation mask must be in [0, 90) deg, got {deg!r}")
    return x


def check_spp_options(el_mask_deg, p_fa) -> None:
    """``deepnav spp``: ``--el-mask`` and ``--pfa``."""
    check_el_mask("--el-mask", el_mask_deg)
    check_probability("--pfa", p_fa)


def check_positive(name: str, v, allow_zero: bool = False) -> float:
    """``v`` finite and > 0 (``>= 0`` with ``allow_zero``)."""
    x = _finite(name, v)
    if x < 0 or (x == 0 and not allow_zero):
        raise ValueError(f"{name}: expected a finite number {'>= 0' if allow_zero else '> 0'}, got {v!r}")
    return x


def check_acquire_options(fs, fif, doppler_max_hz, p_fa, el_mask_deg, aided_window_hz, grid_radius_m,
                          coherent_ms, noncoherent, long_ms) -> None:
    """``deepnav acquire``: rates and windows finite and > 0 (the IF and the grid radius
    >= 0), ``--pfa`` in (0, 1), ``--el-mask`` in
    [0, 90) deg, integration counts >= 1."""
    check_positive("--fs", fs)
    check_positive("--fif", fif, allow_zero=True)        # may exceed fs/2 (band-pass sampling)
    check_positive("--doppler-max", doppler_max_hz)
    check_probability("--pfa", p_fa)
    check_el_mask("el_mask_deg", el_mask_deg)              # library arguments (no CLI option)
    check_positive("aided_window_hz", aided_window_hz)
    check_positive("--grid-radius", grid_radius_m, allow_zero=True)
    for name, n in (("--coherent", coherent_ms), ("--noncoherent", noncoherent), ("--long-ms", long_ms)):
        if int(n) < 1:
            raise ValueError(f"{name}: expected an integer >= 1, got {n!r}")


def check_count(name: str, v, lo: int, hi: int) -> int:
    """An integer option in ``[lo, hi]``."""
    x = _finite(name, v)
    if x != int(x) or not lo <= x <= hi:
        raise ValueError(f"{name}: expected an integer in [{lo}, {hi}], got {v!r}")
    return int(x)


def check_design_options(pulses, g_max, jerk_max, t_powered_max, dt, popsize, maxiter, local_maxfev) -> None:
    """``deepnav design``: ``--pulses`` 1..8, ``--g-max`` finite and > 1 g0 (a launch needs
    more than one g), ``--jerk-max``, ``--t-powered-max``, ``--dt`` finite and > 0, the search
    sizes >= 1 (``--local-maxfev`` >= 0: 0 skips the polish)."""
    check_count("--pulses", pulses, 1, 8)
    if _finite("--g-max", g_max) <= 1.0:
        raise ValueError(f"--g-max: the peak specific force must exceed 1 g0 (a launch), got {g_max!r}")
    check_positive("--jerk-max", jerk_max)
    check_positive("--t-powered-max", t_powered_max)
    check_positive("--dt", dt)
    check_count("--popsize", popsize, 1, 10000)
    check_count("--maxiter", maxiter, 1, 100000)
    check_count("--local-maxfev", local_maxfev, 0, 10 ** 7)
