"""A 200-dimensional system: Hopf detection with ARPACK eigenvalues near the imaginary axis.

x' = Q D(p) Q^T x - |x|^2 x, Q a fixed random orthogonal matrix, D(p) block-diagonal with
100 blocks [[a_k(p), -b_k], [b_k, a_k(p)]] (eigenvalues a_k(p) +- i b_k). Block 0 crosses
the axis at p* (a_0 = g (p - p*)); every other block stays in the left half plane.
In y = Q^T x the system is y' = D(p) y - |y|^2 y: on the critical plane (invariant)
w' = (mu + i b_0) w - w |w|^2 with w = y_1 + i y_2; with |q| = 1 (orthogonal Q keeps it;
see test_continuation_normal_forms) z = w / sqrt(2), z' = (mu + i b_0) z - 2 z |z|^2,
and l1 = Re(c1) / omega = -2 / b_0.
The Jacobian is by finite differences of f (402 evaluations each): the realistic cost.
"""
import numpy as np
import pytest

from continuation import ContinuationOptions, FunctionSystem, Steps, continue_equilibrium

N = 200
P_STAR, GAIN, B0 = 1.2345, 0.8, 3.7


def large_system() -> FunctionSystem:
    k = np.arange(1, N // 2)
    b = np.concatenate([[B0], 0.5 + 0.13 * k])
    Q = np.linalg.qr(np.random.default_rng(7).standard_normal((N, N)))[0]

    def D(p):
        a = np.concatenate([[GAIN * (p - P_STAR)], -0.3 - 0.05 * k + 0.1 * p])
        M = np.zeros((N, N))
        i = 2 * np.arange(N // 2)
        M[i, i] = M[i + 1, i + 1] = a
        M[i, i + 1], M[i + 1, i] = -b, b
        return M

    def f(x, p):
        return Q @ (D(p[0]) @ (Q.T @ x)) - (x @ x) * x

    return FunctionSystem(f, N, ["p"])


def test_hopf_in_200_dimensions():
    opts = ContinuationOptions(parameter="p", p_min=0.0, p_max=2.0, steps=Steps(ds=0.1, ds_max=0.4))
    branch = continue_equilibrium(large_system(), np.zeros(N), [0.0], opts)
    d = branch.diagnostics
    print(f"\n200-D Hopf: {len(branch.points)} points, {d['nfev']} f evaluations, "
          f"{d['njev']} Jacobians, {d['arpack_shifts']} ARPACK shift-inverts, "
          f"band depth {d['eigen_band_depth']:.3g}, {d['seconds']:.2f} s")
    assert branch.success, branch.message
    assert d["eigen_solver"] == "arpack-shift-invert"
    (hb,) = branch.special_of("HB")
    assert hb.p == pytest.approx(P_STAR, rel=1e-8)  # the localisation accuracy
    assert hb.omega == pytest.approx(B0, rel=1e-8)
    # l1 from finite differences of f in 200 dimensions: the 1e-6
    assert hb.first_lyapunov == pytest.approx(-2.0 / B0, rel=1e-6)
    # the guarantee of the shift walk: every eigenvalue with Re > -depth is computed;
    # check it on the crossing pair, a_0(p) + i b_0, at every point where it is that close
    depth = d["eigen_band_depth"]
    assert depth > 0.3
    for pt in branch.points:
        lam = GAIN * (pt.p - P_STAR) + 1j * B0
        if lam.real > -depth:
            assert np.min(np.abs(pt.eigenvalues - lam)) < 1e-8
    # every point: stable exactly when p < p*, and exactly two unstable eigenvalues after
    for pt in branch.points:
        if abs(pt.p - P_STAR) > 1e-6:
            assert pt.stable == (pt.p < P_STAR)
            assert np.sum(pt.eigenvalues.real > 0) == (2 if pt.p > P_STAR else 0)
    # the cost in deterministic units (seconds depend on the machine and its load; with a
    # threaded BLAS on a busy 2-core machine the small ARPACK operations slow down ~10x)
    assert d["nfev"] < 8000 and d["njev"] < 20 and d["arpack_shifts"] < 200
