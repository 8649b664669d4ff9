"""Small local-frame helpers shared by initialisation, statistics and figures."""
from __future__ import annotations

import numpy as np

__all__ = ["_enu_of", "_course"]


def _enu_of(r_e):
    from ..earth import dcm_en_enu, ecef_to_geodetic
    lat, lon, h = ecef_to_geodetic(np.asarray(r_e, float))
    return dcm_en_enu(lat, lon)


def _course(v_e, r_e):
    C = _enu_of(r_e)                                   # ENU -> ECEF
    enu = np.einsum("...ji,...j->...i", C, v_e)
    return np.arctan2(enu[..., 0], enu[..., 1]), np.hypot(enu[..., 0], enu[..., 1])

