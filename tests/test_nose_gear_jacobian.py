"""NoseGear's exact directional derivatives (fmi2GetDirectionalDerivative, from the mbs core's
System::solve_tangents) against central finite differences through the harness.

Every column of df/dx (all states: rigid, modal, their rates, the two tire lag states) and of
df/dp for the inputs V and Fz agrees to 1e-6 relative at: the settled equilibrium at V = 10 m/s,
Fz = 20 kN; a perturbed, moving state there; and a perturbed state at V = 40 m/s, Fz = 30 kN.
NoseGearModes10 (146 states) once, at a perturbed state.

Scaling: each column's error is divided by max(|column|_inf, floor_j), and must stay below
1e-6. The floor is the round-off of the central difference, measured, not guessed: the FMU
returns f to an absolute accuracy delta (its constraint and acceleration solves are refined to
~1e-13 relative, and warm starts from elsewhere change the last digits; delta = the spread of
f(x) after calls at x +- 1e-4 and 1e-3 nominals, as harness.analysis.measure_noise does), so the
quotient (f(x + h) - f(x - h)) / 2h carries delta / h_j, h_j = cbrt(eps) max(|v_j|, nominal_j)
the harness's step. floor_j = 2 delta / h_j / 1e-6 (twice: delta is sampled at four warm starts
only, the differences make many more): a column whose entries are all below it cannot
be checked to 1e-6 of itself by central differences (at the perturbed states delta ~ 2e-7 against
|f| ~ 1.5e7, which bounds e.g. the airframe_z_rate column, |column| ~ 20, to ~5e-3 relative).
"""
from __future__ import annotations

import numpy as np

from harness.analysis import warm_start_spread
from harness.fmi.embedded import embedded_fmu
from harness.fmi.fmu import FmuModel
from harness.fmi.system import FmuSystem, JacobianOptions
from harness.settle import SettleOptions, settle

EPS = np.finfo(float).eps


def roundoff(system: FmuSystem, x: np.ndarray, p: np.ndarray) -> float:
    """delta: how much f(x) changes when the FMU's solves start from nearby states."""
    f0, spread = warm_start_spread(system, x, p, (1e-4, 1e-3))
    return max(spread, EPS * float(np.max(np.abs(f0))))


def scaled_errors(J: np.ndarray, Jfd: np.ndarray, v: np.ndarray, nominal: np.ndarray,
                  delta: float) -> np.ndarray:
    """Per column max |J - Jfd| / max(|J col|_inf, floor_j), floor_j = 2 delta / h_j / 1e-6."""
    h = np.cbrt(EPS) * np.maximum(np.abs(v), nominal)
    floor = 2 * delta / h / 1e-6
    return np.max(np.abs(J - Jfd), axis=0) / np.maximum(np.max(np.abs(J), axis=0), floor)


def compare(model: FmuModel, x: np.ndarray, p: np.ndarray, where: str) -> float:
    """Worst scaled error over df/dx and the V, Fz columns of df/dp; asserts < 1e-6."""
    exact = FmuSystem(model, ["V", "Fz"], jacobian=JacobianOptions(method="directional"))
    central = FmuSystem(model, ["V", "Fz"], jacobian=JacobianOptions(method="central"))
    assert exact.jacobian_method == "directional"
    Jx, Jp = exact.jac_x(x, p), exact.jac_p(x, p)
    Jx_fd, Jp_fd = central.jac_x(x, p), central.jac_p(x, p)
    delta = roundoff(central, x, p)
    ex = scaled_errors(Jx, Jx_fd, x, exact.nominals, delta)
    ep = scaled_errors(Jp, Jp_fd, p, np.array([b.nominal for b in exact.bindings]), delta)
    worst = int(np.argmax(ex))
    raw = np.max(np.abs(Jx - Jx_fd), axis=0) / np.max(np.abs(Jx), axis=0)
    print(f"{where}: delta {delta:.2e}; worst state column {exact.state_names[worst]} {ex[worst]:.2e} "
          f"(unscaled worst {raw.max():.2e}, {np.sum(raw < 1e-6)}/{raw.size} columns < 1e-6 unscaled); "
          f"V {ep[0]:.2e}, Fz {ep[1]:.2e}")
    bad = {exact.state_names[j]: float(ex[j]) for j in np.flatnonzero(~(ex < 1e-6))}
    assert not bad, f"{where}: exact vs central differences: {bad}"
    assert np.all(ep < 1e-6), f"{where}: V, Fz columns {ep}"
    return float(max(ex.max(), ep.max()))


def perturbed(system: FmuSystem, x: np.ndarray, size: float) -> np.ndarray:
    """x moved by `size` nominals in a fixed pattern (every state, rates and tire states too)."""
    k = np.arange(x.size)
    return x + size * system.nominals * np.sin(1.0 + 1.7 * k)


def test_exact_jacobian_matches_central_differences():
    with FmuModel(embedded_fmu("NoseGear")) as model:
        assert model.provides_directional_derivative
        system = FmuSystem(model, ["V", "Fz"])
        assert system.jacobian_method == "directional"  # 'auto' takes the exact one
        p = np.array([10.0, 20e3])
        eq = settle(system, p, options=SettleOptions(t_max=0.0))
        assert eq.success, eq.message
        worst = [compare(model, eq.x, p, "settled, V = 10, Fz = 20 kN"),
                 compare(model, perturbed(system, eq.x, 0.3), p, "perturbed, V = 10, Fz = 20 kN")]
        p2 = np.array([40.0, 30e3])
        x2 = perturbed(system, system.start_state(p2), 0.2)
        worst.append(compare(model, x2, p2, "perturbed, V = 40, Fz = 30 kN"))
        print(f"worst column over the three states: {max(worst):.2e}")


def test_exact_jacobian_with_normal_modes():
    with FmuModel(embedded_fmu("NoseGearModes10")) as model:
        assert model.provides_directional_derivative
        system = FmuSystem(model, ["V", "Fz"])
        p = np.array([25.0, 20e3])
        compare(model, perturbed(system, system.start_state(p), 0.2), p, "NoseGearModes10, perturbed, V = 25")


def test_cached_jacobian_follows_the_state():
    """The FMU caches the whole Jacobian per point (one set of tangent passes answers the
    harness's one call per column); a new state or input gives a new one."""
    with FmuModel(embedded_fmu("NoseGear")) as model:
        system = FmuSystem(model, ["V", "Fz"])
        p = np.array([10.0, 20e3])
        x = system.start_state(p)
        J1 = system.jac_x(x, p)
        x2 = perturbed(system, x, 0.5)
        assert not np.allclose(system.jac_x(x2, p), J1, rtol=1e-6, atol=0)
        assert not np.allclose(system.jac_x(x, np.array([30.0, 20e3])), J1, rtol=1e-6, atol=0)
        np.testing.assert_allclose(system.jac_x(x, p), J1, rtol=1e-9, atol=1e-9 * np.abs(J1).max())
