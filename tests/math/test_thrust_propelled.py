"""Backstepping controller: ω̇d and dV/dt = -W checked along the flow by central differences."""


import numpy as np
import pytest

from thrust_propelled_cases import controllers, packed_states, tilted_path
from fmu_controller.double_integrator import make_law
from fmu_controller.errors import InfeasibleReferenceError, ParameterError
from fmu_controller.saturation import make_saturation
from fmu_controller.thrust_propelled import ThrustPropelledController

G = 9.81
SCALES = [0.5, 5.0, 50.0]  # m and m/s: errors from decimetres to tens of metres


def reference(t):
    """g(t) = g e3 + p̈_d and its two derivatives for a tilted, two-frequency path."""
    _, g, jerk, snap, _ = tilted_path(t)
    return g, jerk, snap


def flow(ctrl, t, x):
    """The closed-loop vector field of x = (p, v, n, ω3) and the controller output."""
    p, v, n, w3 = x[:3], x[3:6], x[6:9], x[9:12]
    g, gd, gdd = reference(t)
    out = ctrl.evaluate(tuple(p), tuple(v), tuple(n), tuple(w3), tuple(g), tuple(gd), tuple(gdd))
    dx = np.concatenate([v, out.a * n - g, np.cross(w3, n), np.cross(n, out.alpha)])
    return dx, out


@pytest.mark.parametrize("ctrl", list(controllers()))
def test_lyapunov_derivative_and_omega_d_dot_along_flow(ctrl):
    rng = np.random.default_rng(11)
    checked = 0
    for t, x in packed_states(rng, 150, SCALES):
        dx, out = flow(ctrl, t, x)
        if out.xi > 1.95:  # too close to the one singular attitude for a finite-difference check
            continue
        h = 1e-5
        xp, xm = x + h * dx, x - h * dx
        for y in (xp, xm):  # stay on the state manifold: |n| = 1, ω3 ⊥ n
            y[6:9] /= np.linalg.norm(y[6:9])
        _, op = flow(ctrl, t + h, xp)
        _, om = flow(ctrl, t - h, xm)
        dV = (op.V - om.V) / (2 * h)
        assert dV == pytest.approx(-out.W, rel=1e-5, abs=1e-6 * (1 + out.V)), (t, x)
        wd_fd = (np.array(op.omega_d) - np.array(om.omega_d)) / (2 * h)
        scale = 1 + np.abs(out.omega_d).max() + np.abs(out.omega_d_dot).max()
        assert np.allclose(out.omega_d_dot, wd_fd, rtol=1e-5, atol=1e-6 * scale), (t, x)
        assert out.W >= 0.0
        checked += 1
    assert checked > 100


@pytest.mark.parametrize("ctrl", list(controllers()))
def test_thrust_bounded_by_design(ctrl):
    rng = np.random.default_rng(5)
    for t, x in packed_states(rng, 300, SCALES):
        x[:6] *= rng.choice([1.0, 1e2, 1e4 / 50])
        g, _, _ = reference(t)
        _, out = flow(ctrl, t, x)
        assert abs(out.a) <= out.T_star_norm + 1e-12
        assert out.T_star_norm <= np.linalg.norm(g) + ctrl.u_norm_bound


def test_vanishing_thrust_vector_is_refused():
    law = make_law(2, make_saturation("sqrt", 1.0, 1.0), make_saturation("sqrt", 1.0, 1.0), beta=0.5)
    ctrl = ThrustPropelledController(law, 1.0, 1.0, 1.0, 1.0)
    # g(t) = -u exactly: p = v = 0 gives u = 0, so take g = 0 (free fall commanded).
    with pytest.raises(InfeasibleReferenceError, match=r"\|T\*\|"):
        ctrl.evaluate((0, 0, 0), (0, 0, 0), (0, 0, 1), (0, 0, 0), (0, 0, 0), (0, 0, 0), (0, 0, 0))


@pytest.mark.parametrize("name", ["k_theta", "c_theta", "k_omega", "gamma_omega"])
def test_gains_must_be_positive(name):
    law = make_law(2, make_saturation("sqrt", 1.0, 1.0), make_saturation("sqrt", 1.0, 1.0), beta=0.5)
    gains = dict(k_theta=1.0, c_theta=1.0, k_omega=1.0, gamma_omega=1.0)
    gains[name] = 0.0
    with pytest.raises(ParameterError, match=f"{name} = 0.0"):
        ThrustPropelledController(law, **gains)
