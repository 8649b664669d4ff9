"""Huber (robust) weighting inside the engine's batch update: checked against the
closed-form Kalman update with each outlying row's variance inflated by z / k, where
z is the row's normalized prior residual (independent dense numpy algebra)."""
import numpy as np

from deepnav.estimation._update_kernels import batch_update


def _case(seed=3, n=9, na=4, m=7):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    P = 0.05 * (A @ A.T + n * np.eye(n))
    x = rng.normal(size=n) * 0.1
    aidx = np.array([0, 2, 5, 7])[:na]
    Ha = rng.normal(size=(m, na))
    Rd = rng.uniform(0.5, 2.0, m)
    nu = rng.normal(size=m)
    nu[2] += 14.0         # an outlier above k, below the gate
    nu[5] -= 12.0
    return P, x, aidx, Ha, nu, Rd


def _dense(P, x, aidx, Ha, nu, Rd, k):
    n = P.shape[0]
    H = np.zeros((Ha.shape[0], n))
    H[:, aidx] = Ha
    res = nu - H @ x
    S = np.einsum("ij,jk,ik->i", H, P, H) + Rd
    z = np.abs(res) / np.sqrt(S)
    Reff = np.where(z > k, Rd * z / k, Rd) if k > 0 else Rd
    Sm = H @ P @ H.T + np.diag(Reff)
    K = P @ H.T @ np.linalg.inv(Sm)
    IKH = np.eye(n) - K @ H
    return x + K @ res, IKH @ P @ IKH.T + K @ np.diag(Reff) @ K.T, res, S, z


def _kernel(P, x, aidx, Ha, nu, Rd, k, gate=100.0):
    P, x = P.copy(), x.copy()
    m = Ha.shape[0]
    res, s, ok = np.zeros(m), np.zeros(m), np.zeros(m, np.bool_)
    batch_update(P, x, aidx, np.ascontiguousarray(Ha), nu.copy(), Rd.copy(), m, gate, res, s, ok, k)
    return x, P, res, s, ok


def test_huber_matches_inflated_closed_form():
    P, x, aidx, Ha, nu, Rd = _case()
    k = 1.5
    xd, Pd, resd, Sd, z = _dense(P, x, aidx, Ha, nu, Rd, k)
    assert (z > k).sum() >= 2                        # the case exercises the weighting
    xk, Pk, resk, sk, ok = _kernel(P, x, aidx, Ha, nu, Rd, k)
    assert ok.all()
    np.testing.assert_allclose(xk, xd, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(Pk, Pd, rtol=1e-10, atol=1e-12)
    # the reported S is the un-inflated prior (consistency statistics see the raw row)
    np.testing.assert_allclose(sk, Sd, rtol=1e-12)
    np.testing.assert_allclose(resk, resd, rtol=1e-12)


def test_huber_zero_is_plain_update_and_differs_with_outliers():
    P, x, aidx, Ha, nu, Rd = _case()
    x0, P0, *_ = _kernel(P, x, aidx, Ha, nu, Rd, 0.0)
    xd, Pd, *_ = _dense(P, x, aidx, Ha, nu, Rd, 0.0)
    np.testing.assert_allclose(x0, xd, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(P0, Pd, rtol=1e-10, atol=1e-12)
    xh, *_ = _kernel(P, x, aidx, Ha, nu, Rd, 1.5)
    assert np.max(np.abs(xh - x0)) > 1e-3           # the outliers pull less
