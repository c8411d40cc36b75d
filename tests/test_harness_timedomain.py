"""settle, simulate and classify against closed forms: TrailingWheel's Routh-Hurwitz critical
speeds and characteristic roots, and the damped oscillator inside Mass_Damper."""
import numpy as np
import pytest

from harness.fmi.fmu import FmuModel
from harness.fmi.system import FmuSystem
from harness.settle import SettleOptions, settle
from harness.timedomain import ClassifyOptions, IntegratorOptions, classify, envelope_rate, simulate


@pytest.fixture(scope="module")
def wheel(trailing_wheel_fmu):
    with FmuModel(trailing_wheel_fmu) as model:
        yield FmuSystem(model, ["V"])


def test_critical_speeds_of_the_closed_form(trailing_wheel):
    low, high = trailing_wheel.critical_speeds()
    assert 4.7 < low < 4.85 and 50.0 < high < 50.5  # the "about 4.78 and 50.3"
    for V in (low, high):  # the least damped pair of roots crosses the axis there
        assert abs(max(trailing_wheel.eigenvalues(V=V).real)) < 1e-9


@pytest.fixture(scope="module")
def settled(wheel):
    """The touchdown: simulated first (not Newton from the start values), then polished."""
    return settle(wheel, [3.0], SettleOptions(newton_first=False))


def test_settle_from_the_start_values(settled):
    result = settled
    assert result.success and result.settled
    # the equilibrium is 0 for every V; the start value psi = 0.05 has decayed
    np.testing.assert_allclose(result.x, 0.0, atol=1e-12)
    assert result.residual < 1e-9 and result.newton_iterations <= 2
    assert result.calls["f"] > 100 and result.calls["jac_x"] >= 1 and result.seconds > 0


@pytest.mark.parametrize("factor, expected", [(0.6, "s"), (1.5, "u"), ("high", "s")])
def test_classify_below_between_and_above_the_critical_speeds(wheel, settled, trailing_wheel, factor,
                                                              expected):
    low, high = trailing_wheel.critical_speeds()
    V = 1.3 * high if factor == "high" else factor * low
    x_eq = settled.x  # settled at V = 3; 0 is the equilibrium at every V
    result = classify(wheel, x_eq, [V], output="psi", options=ClassifyOptions(t_end=3.0))
    assert result.verdict == expected and result.success
    # The fitted envelope rate is the real part of the least damped root: a line through
    # ~20 peaks of a nearly linear run (amplitude 1e-4 rad), sampled every 0.75 ms, so the
    # peaks sit slightly off the envelope; measured within 0.3 %, allowed 1 % + 0.005/s.
    rate = max(trailing_wheel.eigenvalues(V=V).real)
    assert result.rate == pytest.approx(rate, rel=0.01, abs=0.005)


def test_classify_through_an_output_and_marginal_verdict(wheel, trailing_wheel):
    """At the critical speed the rate is ~0: 'm' (within rate_tol); Mz = -e Fy as output."""
    low, _ = trailing_wheel.critical_speeds()
    result = classify(wheel, np.zeros(3), [low], output="Mz", options=ClassifyOptions(t_end=2.0))
    assert result.verdict == "m" and abs(result.rate) < 0.05


def test_simulate_matches_the_damped_oscillator(vendor_fmus):
    """Mass_Damper: s'' = -(d s' + c (s - s0)) / m from s(0) = 0.5, s'(0) = 0, i.e.
    s(t) = s0 - (s0 - 0.5) e^(-zeta t) (cos w t + zeta / w sin w t), w = sqrt(c/m - zeta^2)."""
    with pytest.warns(UserWarning), FmuModel(vendor_fmus["Mass_Damper"]) as model:
        system = FmuSystem(model)
        x0 = system.start_state(np.zeros(0))
        np.testing.assert_array_equal(x0, [0.5, 0.0])
        t = np.linspace(0, 0.5, 201)
        run = simulate(system, x0, [], 0.5, t_eval=t, options=IntegratorOptions(rtol=1e-9, atol=1e-12))
        assert run.success and run.nsteps > 10
        d, c, m = (float(model.variables[n].start) for n in ("damper.d", "spring.c", "mass.m"))
    zeta = d / (2 * m)
    w = np.sqrt(c / m - zeta ** 2)
    exact = 1.0 - 0.5 * np.exp(-zeta * t) * (np.cos(w * t) + zeta / w * np.sin(w * t))
    # BDF at rtol 1e-9 over ~8 periods: global error well below 1e-6 of the 0.5 amplitude
    np.testing.assert_allclose(run.x[0], exact, atol=5e-7)


def test_envelope_rate_of_a_known_signal():
    t = np.linspace(0, 10, 5000)
    rate, tp, _ = envelope_rate(t, 0.3 * np.exp(-0.7 * t) * np.cos(9 * t))
    assert rate == pytest.approx(-0.7, rel=1e-3)  # peaks sit within a sample of the envelope
    assert tp.size > 10
    rate, _, _ = envelope_rate(t, np.exp(0.2 * t))  # not oscillating: fit of log|d| itself
    assert rate == pytest.approx(0.2, rel=1e-9)
