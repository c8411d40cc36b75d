"""Limit cycles of the Hopf normal form, against their closed form.

    x' = mu x - y + s x (x^2 + y^2),   y' = x + mu y + s y (x^2 + y^2)

In polar form r' = mu r + s r^3, theta' = 1: the cycle is the circle r^2 = -mu / s (mu > 0
for s < 0, mu < 0 for s > 0), of period 2 pi exactly; the amplitude (max - min)/2 of x and
of y is r. Its nontrivial Floquet exponent is the radial linearisation
d/dr (mu r + s r^3) = mu + 3 s r^2 = -2 mu, so the multiplier is exp(-2 mu T): inside the
unit circle (stable) for s < 0, outside (unstable) for s > 0.

With l1 as normal_form.py computes it (|q| = 1, <p, q> = 1; l1 = 2 s here) the cycle near
onset is x = x* + 2 Re(z q) with |z|^2 = -sigma' mu / (omega l1), sigma' = d Re(lambda)/d mu:
the amplitude of state i is 2 |q_i| sqrt(-sigma' mu / (omega l1)).
"""
import json
from dataclasses import replace

import numpy as np
import pytest

from continuation import CYCLE_STEPS, CycleBranch, CycleOptions, continue_cycles, resume_cycles
from continuation.normal_form import first_lyapunov, hopf_eigenvectors
from continuation.system import ExtendedSystem, FunctionSystem

# The circle is a trigonometric polynomial, which degree-4 collocation on 20 intervals
# reproduces to ~1e-11 (measured) in amplitude, period and multiplier; 1e-8 leaves room
# for the Newton tolerance (1e-10 relative) and for platform differences in rounding.
TOL = 1e-8


def hopf_normal_form(s: float) -> FunctionSystem:
    def f(x, p):
        mu, r2 = p[0], x[0] ** 2 + x[1] ** 2
        return np.array([mu * x[0] - x[1] + s * x[0] * r2, x[0] + mu * x[1] + s * x[1] * r2])

    def jac_x(x, p):
        mu, r2 = p[0], x[0] ** 2 + x[1] ** 2
        return np.array([[mu + s * r2 + 2 * s * x[0] ** 2, -1.0 + 2 * s * x[0] * x[1]],
                         [1.0 + 2 * s * x[0] * x[1], mu + s * r2 + 2 * s * x[1] ** 2]])
    return FunctionSystem(f, 2, ["mu"], ["x", "y"], jac_x=jac_x)


def family(s: float, bound: float):
    opts = CycleOptions(parameter="mu", p_min=min(bound, 0.0), p_max=max(bound, 0.0),
                        steps=replace(CYCLE_STEPS, ds=0.02, ds_max=0.05), ntst=20, ncol=4)
    branch = continue_cycles(hopf_normal_form(s), np.zeros(2), np.array([0.0]), 1.0, opts)
    assert branch.success, branch.message
    return branch


@pytest.fixture(scope="module")
def supercritical():
    return family(-1.0, 0.2)


def test_family_starts_at_the_hopf_point_and_ends_on_the_bound(supercritical):
    labels = [pt.label for pt in supercritical.points]
    assert labels[0] == "HB" and labels[-1] == "UZ"
    assert supercritical.points[0].p == 0.0 and np.all(supercritical.points[0].amplitude == 0)
    assert supercritical.points[-1].p == 0.2
    assert len(supercritical.points) > 5
    # supercritical: the cycles exist on the side mu > 0 where the equilibrium is unstable
    assert np.all(supercritical.p[1:] > 0)
    assert np.all(np.diff(supercritical.p) > 0)
    assert supercritical.diagnostics["newton_iterations"] > 0


def test_amplitude_is_sqrt_mu(supercritical):
    mu = supercritical.p[1:]
    error = np.abs(supercritical.amplitude[1:] - np.sqrt(mu)[:, None])
    assert error.max() < TOL


def test_period_is_two_pi(supercritical):
    assert np.abs(supercritical.period - 2 * np.pi).max() < TOL


def test_floquet_multipliers_and_stability(supercritical):
    for pt in supercritical.points[1:]:
        trivial, other = sorted(pt.multipliers, key=lambda m: abs(m - 1.0))
        assert abs(trivial - 1.0) < TOL
        assert pt.trivial_multiplier_error < TOL
        assert abs(other - np.exp(-2 * pt.p * pt.period)) < TOL
        assert pt.stable
    assert supercritical.diagnostics["max_trivial_multiplier_error"] < TOL


def test_subcritical_cycles_are_unstable():
    branch = family(1.0, -0.2)
    pts = branch.points[1:]
    assert all(pt.p < 0 for pt in pts)
    for pt in pts:
        assert np.abs(pt.amplitude - np.sqrt(-pt.p)).max() < TOL
        other = max(pt.multipliers, key=lambda m: abs(m - 1.0))
        assert abs(other - np.exp(-2 * pt.p * pt.period)) < TOL * abs(other)
        assert not pt.stable


@pytest.mark.parametrize("s", [-1.0, -0.3])
def test_amplitude_from_the_first_lyapunov_coefficient(s):
    """sqrt(-mu/l1) in normal_form.py's scaling: 2 |q_i| sqrt(-mu / (omega l1)), exact here
    (the normal form has no higher-order terms); l1 from finite differences is accurate to
    ~1e-9 relative, so 1e-6 is a comfortable bound."""
    system = hopf_normal_form(s)
    ext = ExtendedSystem(system, np.array([0.0]), 0)
    A = ext.jac_x(np.zeros(2), 0.0)
    l1 = first_lyapunov(ext, np.zeros(2), 0.0, A, 1.0)
    q, _ = hopf_eigenvectors(A, 1.0)
    branch = family(s, 0.1)
    for pt in branch.points[1:]:
        predicted = 2 * np.abs(q) * np.sqrt(-pt.p / l1)
        assert pt.amplitude == pytest.approx(predicted, rel=1e-6)


def test_hidden_normal_form_in_three_dimensions():
    """The normal form coupled to a stable direction and disguised by a near-identity change
    of coordinates (as in test_continuation_normal_forms): on the centre manifold
    r' = mu r + (s + k m / lam) r^3 + O(r^5), and x1 = xi1 is the first polar coordinate,
    so amp(x1) = sqrt(-mu / (s + k m / lam)) (1 + O(mu)). The ratio to this leading term
    is fitted linearly in mu; its intercept is the limit at onset, 1. The fit leaves out
    the O(mu^2) curvature (measured ~5e-5 mu^2 <= 2e-8 on mu <= 0.02), and the intercept
    comes out 1 to ~1e-9: 1e-6 bounds both with room."""
    s, k, m, lam, a, b = -1.0, 1.0, 0.5, 2.0, 0.7, -1.3

    def f(x, p):
        mu = p[0]
        xi1, xi2 = x[0], x[1] - a * x[0] ** 2
        xi3 = x[2] - b * x[0] * x[1]
        r2 = xi1 ** 2 + xi2 ** 2
        g1 = mu * xi1 - xi2 + s * xi1 * r2 + k * xi1 * xi3
        g2 = xi1 + mu * xi2 + s * xi2 * r2 + k * xi2 * xi3
        g3 = -lam * xi3 + m * r2
        dx2 = g2 + 2 * a * xi1 * g1
        return np.array([g1, dx2, g3 + b * (g1 * x[1] + x[0] * dx2)])

    opts = CycleOptions(parameter="mu", p_min=-1.0, p_max=0.02,
                        steps=replace(CYCLE_STEPS, ds=0.004, ds_max=0.01),
                        ntst=20, ncol=4, amplitude0=1e-3)
    branch = continue_cycles(FunctionSystem(f, 3, ["mu"]), np.zeros(3), np.array([0.0]),
                             1.0, opts)
    assert branch.success, branch.message
    mu = branch.p[1:]
    assert np.all(mu > 0)
    ratio = branch.amplitude[1:, 0] / np.sqrt(mu / -(s + k * m / lam))
    _, intercept = np.polyfit(mu, ratio, 1)
    assert intercept == pytest.approx(1.0, abs=1e-6)
    assert all(pt.stable for pt in branch.points[1:])


def between_two_hopf_points(unit: float = 1.0, stiff: float = 0.0) -> FunctionSystem:
    """The normal form with mu (1 - mu) in place of mu: Hopf points at mu = 0 and mu = 1 and
    the circles r^2 = mu (1 - mu) between them, period 2 pi. The second state is measured in
    1 / unit (y = Y / unit); with `stiff` a third state z' = -stiff z + x^2 that follows x^2
    without acting back: its multiplier exp(-stiff T) is ~0."""
    def f(u, p):
        g = p[0] * (1.0 - p[0])
        x, y = u[0], u[1] / unit
        r2 = x ** 2 + y ** 2
        dx, dy = g * x - y - x * r2, x + g * y - y * r2
        return np.array([dx, unit * dy] + ([-stiff * u[2] + x ** 2] if stiff else []))
    return FunctionSystem(f, 3 if stiff else 2, ["mu"], ["x", "y", "z"][:3 if stiff else 2])


def hopf_to_hopf(system: FunctionSystem, max_points: int = CYCLE_STEPS.max_points, **options):
    steps = replace(CYCLE_STEPS, ds=0.02, ds_max=0.1, max_points=max_points)
    opts = CycleOptions(**{"parameter": "mu", "p_min": -0.5, "p_max": 1.5, "steps": steps,
                           "ntst": 20, "ncol": 4, **options})
    return continue_cycles(system, np.zeros(system.n), np.array([0.0]), 1.0, opts)


def test_family_ends_where_its_amplitude_returns_to_zero():
    """From mu = 0 to the other Hopf point mu = 1, where the family ends (HB) instead of
    passing through the equilibrium and coming back (the same circles again, and a fold that
    no corrector can locate); the Hopf point is located on the equilibria (Newton, and Brent
    on the real part of the eigenvalue, which the central-difference Jacobian gives to
    eps^(2/3) ~ 4e-11: measured 4e-11 from mu = 1), the circles are r^2 = mu (1 - mu) all
    the way (TOL)."""
    branch = hopf_to_hopf(between_two_hopf_points())
    assert branch.success, branch.message
    assert branch.diagnostics["end"] == "hopf" and not branch.diagnostics["warnings"]
    assert [pt.label for pt in branch.points][::len(branch.points) - 1] == ["HB", "HB"]
    assert [sp.label for sp in branch.special] == ["HB", "HB"]   # no LPC where mu turns
    end = branch.points[-1]
    assert abs(end.p - 1.0) < 1e-9 and np.all(end.amplitude == 0)
    assert end.period == pytest.approx(2 * np.pi, rel=1e-12)
    assert np.all(np.diff(branch.p) > 0)
    mu = branch.p[1:-1]
    assert np.abs(branch.amplitude[1:-1] - np.sqrt(mu * (1 - mu))[:, None]).max() < TOL


def test_without_the_end_the_family_passes_through_and_turns_back():
    branch = hopf_to_hopf(between_two_hopf_points(), end_at_hopf=False, max_points=40)
    assert branch.p.max() == pytest.approx(1.0, abs=1e-3)
    assert branch.p[-1] < branch.p.max() - 0.1   # running back over the same circles


def test_state_scales_take_the_units_out_of_the_arclength():
    """y in units of 1e-4 (Y = 1e4 y) swamps the arclength in Y: the family crawls and its
    points run out far from mu = 1; with scales (1, 1e4) it is the family of the plain
    system, point by point, Y's amplitude 1e4 times y's (to the error of the central-
    difference Jacobians, whose steps are not in units of the scales: measured 4e-9)."""
    plain = hopf_to_hopf(between_two_hopf_points())
    crawling = hopf_to_hopf(between_two_hopf_points(1e4), max_points=len(plain.points))
    assert crawling.diagnostics["end"] == "budget" and crawling.p.max() < 0.5
    scaled = hopf_to_hopf(between_two_hopf_points(1e4), scales=(1.0, 1e4),
                          amplitude0=CycleOptions.amplitude0)
    assert scaled.diagnostics["end"] == "hopf" and len(scaled.points) == len(plain.points)
    assert np.allclose(scaled.p, plain.p, rtol=1e-8, atol=1e-12)
    assert np.allclose(scaled.amplitude[:, 1], 1e4 * plain.amplitude[:, 1], rtol=1e-8, atol=1e-12)


def test_the_multiplier_of_an_unresolved_stiff_mode_is_set_aside():
    """z' = -1e6 z + x^2 beside the circles: on 10 intervals of a period 2 pi the mesh
    makes prod_j R(lam T h_j) = exp(-2 m (m + 1) ntst^2 / (1e6 T)) = 0.99936 of its
    multiplier exp(-2 pi 1e6) (test_periodic_collocation; the adapted mesh of a circle is
    uniform to 3e-9), which would pass for the second multiplier; it is flagged unresolved,
    the resolved ones are the circle's own, 1 and exp(-2 g T) (the radial derivative of
    g r - r^3 on r^2 = g, g = mu (1 - mu))."""
    stiff = 1e6
    branch = hopf_to_hopf(between_two_hopf_points(stiff=stiff), ntst=10, p_max=0.4)
    assert branch.success, branch.message
    hidden = 0
    for pt in branch.points[1:-1]:
        assert np.count_nonzero(~pt.resolved) == 1
        spurious = pt.multipliers[~pt.resolved][0]
        predicted = np.exp(-2 * 4 * 5 * 10 ** 2 / (stiff * pt.period))
        assert spurious == pytest.approx(predicted, abs=1e-8)
        radial = np.exp(-2 * pt.period * pt.p * (1 - pt.p))
        assert np.sort(np.abs(pt.multipliers[pt.resolved])) == pytest.approx([radial, 1.0], abs=TOL)
        assert pt.stable
        hidden += abs(spurious) > radial
    assert hidden >= 3  # where the spurious multiplier would have been read as the second


def test_resume_from_the_checkpoint_is_the_uninterrupted_run():
    """A family stopped by its point budget keeps a checkpoint, which survives the JSON
    document; resumed with a larger budget it finds exactly the points of one run."""
    system = between_two_hopf_points()
    whole = hopf_to_hopf(system)
    part = hopf_to_hopf(system, max_points=6)
    assert part.checkpoint is not None and part.points[-1].label == "UZ"
    seen = []
    resumed = resume_cycles(system, CycleBranch.from_dict(json.loads(json.dumps(part.to_dict()))),
                            CycleOptions(parameter="mu", p_min=-0.5, p_max=1.5,
                                         steps=replace(CYCLE_STEPS, ds=0.02, ds_max=0.1),
                                         ntst=20, ncol=4),
                            on_point=lambda b: seen.append(len(b.points)))
    assert resumed.checkpoint is None and resumed.diagnostics["end"] == "hopf"
    assert [pt.label for pt in resumed.points] == [pt.label for pt in whole.points]
    for name in ("p", "period", "amplitude"):
        assert np.array_equal(getattr(resumed, name), getattr(whole, name))
    assert seen == list(range(7, len(whole.points)))  # at the start, after every regular point
    assert resumed.diagnostics["newton_iterations"] >= whole.diagnostics["newton_iterations"]
