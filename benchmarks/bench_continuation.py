"""Accuracy and cost of equilibrium continuation against closed forms, as a table.

    PYTHONPATH=. python benchmarks/bench_continuation.py

Rows: Brusselator (HB at B = 1 + A^2, omega = A), Lorenz (HB at r = s(s+b+3)/(s-b-1),
omega^2 = b(s + r)), and the block-diagonal system of tests/test_continuation_large.py
at several sizes, with dense eigenvalues and with the ARPACK shift walk.
"""
from __future__ import annotations

import numpy as np

from continuation import ContinuationOptions, FunctionSystem, Steps, continue_equilibrium


def brusselator(A: float):
    def f(x, p):
        return np.array([p[0] - (p[1] + 1) * x[0] + x[0] ** 2 * x[1], p[1] * x[0] - x[0] ** 2 * x[1]])
    opts = ContinuationOptions(parameter="B", p_min=0.5, p_max=A * A + 4, steps=Steps(ds=0.05))
    return FunctionSystem(f, 2, ["A", "B"]), [A, 0.5 / A], [A, 0.5], opts, 1 + A * A, A


def lorenz(sigma: float, b: float):
    def f(x, p):
        return np.array([sigma * (x[1] - x[0]), p[0] * x[0] - x[1] - x[0] * x[2], x[0] * x[1] - b * x[2]])
    r = sigma * (sigma + b + 3) / (sigma - b - 1)
    c = np.sqrt(b)
    opts = ContinuationOptions(parameter="r", p_min=2.0, p_max=r + 5, steps=Steps(ds=0.1, ds_max=2.0))
    return FunctionSystem(f, 3, ["r"]), [c, c, 1.0], [2.0], opts, r, np.sqrt(b * (sigma + r))


def blocks(n: int, dense: bool, p_star: float = 1.2345, b0: float = 3.7):
    k = np.arange(1, n // 2)
    b = np.concatenate([[b0], 0.5 + 0.13 * k])
    Q = np.linalg.qr(np.random.default_rng(7).standard_normal((n, n)))[0]
    i = 2 * np.arange(n // 2)

    def f(x, p):
        a = np.concatenate([[0.8 * (p[0] - p_star)], -0.3 - 0.05 * k + 0.1 * p[0]])
        y = Q.T @ x
        dy = np.empty(n)
        dy[i] = a * y[i] - b * y[i + 1]
        dy[i + 1] = b * y[i] + a * y[i + 1]
        return Q @ dy - (x @ x) * x
    opts = ContinuationOptions(parameter="p", p_min=0.0, p_max=2.0, steps=Steps(ds=0.1, ds_max=0.4),
                               dense_max_n=n if dense else n - 1)
    return FunctionSystem(f, n, ["p"]), np.zeros(n), [0.0], opts, p_star, b0


def main() -> None:
    cases = [("Brusselator A=2", brusselator(2.0)), ("Lorenz 10, 8/3", lorenz(10.0, 8 / 3)),
             ("Lorenz 16, 4", lorenz(16.0, 4.0))]
    cases += [(f"blocks n={n} {'dense' if d else 'arpack'}", blocks(n, d))
              for n in (100, 200, 400) for d in (True, False)]
    print(f"{'case':<24} {'p_HB rel err':>12} {'omega rel err':>13} {'l1':>12} "
          f"{'points':>6} {'f evals':>8} {'Jacobians':>9} {'seconds':>8}")
    for name, (system, x0, p0, opts, p_ref, w_ref) in cases:
        branch = continue_equilibrium(system, x0, p0, opts)
        d = branch.diagnostics
        (hb,) = branch.special_of("HB")
        print(f"{name:<24} {abs(hb.p / p_ref - 1):12.2e} {abs(hb.omega / w_ref - 1):13.2e} "
              f"{hb.first_lyapunov:12.5g} {len(branch.points):6d} {d['nfev']:8d} "
              f"{d['njev']:9d} {d['seconds']:8.2f}")


if __name__ == "__main__":
    main()
