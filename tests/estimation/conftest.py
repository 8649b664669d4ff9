import numpy as np
import pytest


def _synthetic(frame, idx, t, r_l, v_l, rng, M=10, pr_sig=10 / 3, prr_sig=0.1, clk=(100.0, 0.5)):
    """Satellites on circular 26 560 km orbits (inertial), measurements of eqs. 3-4 in l."""
    from deepnav.estimation.engine import GnssEpochs
    K = len(idx)
    Rs = 26_560e3
    n = np.sqrt(3.986004418e14 / Rs ** 3)
    incl = np.radians(55)
    raan = np.linspace(0, 2 * np.pi, M, endpoint=False)
    u0 = rng.uniform(0, 2 * np.pi, M)
    sp = np.empty((K, M, 3))
    sv = np.empty((K, M, 3))
    for m in range(M):
        u = u0[m] + n * t
        x = np.stack([np.cos(u), np.sin(u), 0 * u], -1) * Rs
        xd = np.stack([-np.sin(u), np.cos(u), 0 * u], -1) * Rs * n
        c, s = np.cos(raan[m]), np.sin(raan[m])
        Ri = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.array(
            [[1, 0, 0], [0, np.cos(incl), -np.sin(incl)], [0, np.sin(incl), np.cos(incl)]])
        sp[:, m] = (x @ Ri.T) @ frame.C_il - frame.r0_l
        sv[:, m] = (xd @ Ri.T) @ frame.C_il
    cdt = clk[0] + clk[1] * t
    rho = np.linalg.norm(sp - r_l[:, None], axis=-1)
    u = (sp - r_l[:, None]) / rho[..., None]
    pr = rho + cdt[:, None] + rng.standard_normal((K, M)) * pr_sig
    prr = np.einsum("kmi,kmi->km", sv - v_l[:, None], u) + clk[1] + rng.standard_normal((K, M)) * prr_sig
    vis = np.einsum("kmi,ki->km", sp + frame.r0_l, r_l + frame.r0_l) > 0
    return GnssEpochs(idx=idx, sat_pos=sp, sat_vel=sv, pr=pr, prr=prr, pr_sigma=np.full((K, M), pr_sig),
                      prr_sigma=np.full((K, M), prr_sig), ok=vis)


@pytest.fixture
def synthetic_gnss():
    return _synthetic
